"""rl-zoo3 ``--conf-file impedance_gym.train.zoo_sac``: the shipped SAC hyperparameters (see :mod:`.zoo`)."""

from .zoo import zoo_hyperparams

hyperparams = zoo_hyperparams("sac")
