# PPO on impedance_gym/UnitMass-v1: the default algorithm of this env (default: true). UnitMass-v0's ppo.yml
# at the setting of v0's 1M-step campaign (issue 13; docs/training.md): 256 bodies of the numpy-batched
# VectorEnv (run.vec_env: vector), n_steps 32 and batch 1024, i.e. 8192 steps and 80 gradient steps per
# rollout; learning from scratch (the vector env cannot carry the single-env ResidualWrapper).
# hyperparams: one rl-zoo3 entry; run: impedance-gym train's own settings, in environment steps summed over the envs.
default: true
hyperparams:
  n_timesteps: 1000000
  policy: MlpPolicy
  n_envs: 256
  normalize: true
  n_steps: 32
  batch_size: 1024
  n_epochs: 10
  gamma: 0.98
  gae_lambda: 0.95
  learning_rate: 0.001
  clip_range: 0.2
  ent_coef: 0.0
  policy_kwargs: dict(log_std_init=-1.0, net_arch=[64, 64])
run:
  eval_freq: 25000
  n_eval_episodes: 30
  checkpoint_freq: 100000
  vec_env: vector
