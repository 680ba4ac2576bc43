env_id: impedance_gym/PegInHole-v1
algo: ppo
gains: variable_kd
seed: 1
steps: 100000
n_envs: 2
env_kwargs:
  fixed_gains:
    K:
    - 500
    - 500
    - 2500
    - 50
    - 50
    - 50
    damping_ratio: 1.5
  gains: variable_kd
hyperparams:
  n_timesteps: 100000
  policy: MlpPolicy
  n_envs: 2
  normalize: dict(norm_obs=True, norm_reward=True)
  env_wrapper:
  - impedance_gym.policies.ResidualWrapper:
      residual_scale: 0.05
      gain_origin: fixed
  n_steps: 512
  batch_size: 128
  n_epochs: 10
  gamma: 0.99
  gae_lambda: 0.95
  learning_rate: 0.0003
  clip_range: 0.2
  ent_coef: 0.0
  target_kl: 0.02
  policy_kwargs: dict(log_std_init=-3.0, net_arch=[256, 256])
  env_kwargs:
    fixed_gains:
      K:
      - 500
      - 500
      - 2500
      - 50
      - 50
      - 50
      damping_ratio: 1.5
    gains: variable_kd
run:
  eval_freq: 50000
  n_eval_episodes: 10
  checkpoint_freq: 50000
  keep_checkpoints: 2
  torch_threads: 1
  device: cpu
  vec_env: dummy
hyperparams_file: train/hyperparams/PegInHole-v1/ppo.yml
