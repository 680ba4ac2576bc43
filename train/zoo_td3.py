"""rl-zoo3 ``--conf-file impedance_gym.train.zoo_td3``: the shipped TD3 hyperparameters (see :mod:`.zoo`)."""

from .zoo import zoo_hyperparams

hyperparams = zoo_hyperparams("td3")
