env_id: impedance_gym/UnitMass-v1
algo: ppo
gains: fixed
seed: 1
steps: 1000000
n_envs: 256
env_kwargs:
  fixed_gains:
    K: 448.1
    damping_ratio: 2.0
  gains: fixed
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
  env_kwargs:
    fixed_gains:
      K: 448.1
      damping_ratio: 2.0
    gains: fixed
run:
  eval_freq: 25000
  n_eval_episodes: 30
  checkpoint_freq: 100000
  keep_checkpoints: 2
  torch_threads: 1
  device: cpu
  vec_env: vector
hyperparams_file: train/hyperparams/UnitMass-v1/ppo.yml
