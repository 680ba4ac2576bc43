env_id: impedance_gym/Door-v0
algo: sac
gains: fixed
seed: 1
steps: 30000
n_envs: 2
env_kwargs:
  gains: fixed
hyperparams:
  n_timesteps: 30000
  policy: MlpPolicy
  n_envs: 2
  normalize: dict(norm_obs=True, norm_reward=False)
  env_wrapper:
  - impedance_gym.policies.ResidualWrapper:
      residual_scale: 0.2
  learning_rate: 0.0003
  buffer_size: 100000
  batch_size: 256
  learning_starts: 1000
  ent_coef: auto_0.05
  gamma: 0.99
  tau: 0.005
  train_freq: 1
  gradient_steps: 1
  policy_kwargs: dict(net_arch=[256, 256])
  env_kwargs:
    gains: fixed
run:
  eval_freq: 5000
  n_eval_episodes: 10
  checkpoint_freq: 10000
  keep_checkpoints: 2
  torch_threads: 1
  device: cpu
  vec_env: subproc
hyperparams_file: train/hyperparams/Door-v0/sac.yml
