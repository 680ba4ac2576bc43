"""rl-zoo3 ``--conf-file impedance_gym.train.zoo_ppo``: the shipped PPO hyperparameters (see :mod:`.zoo`)."""

from .zoo import zoo_hyperparams

hyperparams = zoo_hyperparams("ppo")
