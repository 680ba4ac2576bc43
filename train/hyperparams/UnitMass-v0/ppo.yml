# PPO on impedance_gym/UnitMass-v0: the default algorithm of this env (default: true).
# The training envs are UnitMass-v0's own numpy-batched VectorEnv (run.vec_env: vector, 16 bodies in one
# call; impedance_gym.envs.unit_mass_v0_vector), 16 x 64 = 1024 steps per rollout as with the former
# 2 DummyVecEnv envs x 512. Measured (docs/training.md): the batched env steps 256 bodies at about 120x
# the steps per CPU-second of one UnitMass-v0, so the PPO update, not the env, is now most of the wall-clock;
# at the same wall-clock this config reaches a higher evaluation return than sac.yml (docs/training_unit_mass.png).
# hyperparams: one rl-zoo3 entry (python -m rl_zoo3.train reads it through impedance_gym.train.zoo_ppo).
# run: impedance-gym train's own settings, in environment steps summed over the envs.
default: true
hyperparams:
  n_timesteps: 100000
  policy: MlpPolicy
  n_envs: 16
  normalize: true
  n_steps: 64
  batch_size: 128
  n_epochs: 10
  gamma: 0.98
  gae_lambda: 0.95
  learning_rate: 0.001
  clip_range: 0.2
  ent_coef: 0.0
  policy_kwargs: dict(log_std_init=-1.0, net_arch=[64, 64])
run:
  eval_freq: 10000
  n_eval_episodes: 20
  checkpoint_freq: 20000
  vec_env: vector
