env_id: impedance_gym/UnitMass-v1
algo: sbx_sac
gains: fixed
seed: 1
steps: 200000
n_envs: 1
env_kwargs:
  gain_rate_limit:
    K: 0.405
    damping_ratio: 0.15
  fixed_gains:
    K: 448.1
    damping_ratio: 2.0
  gains: fixed
hyperparams:
  n_timesteps: 200000
  policy: MlpPolicy
  n_envs: 1
  normalize: dict(norm_obs=True, norm_reward=False)
  env_kwargs:
    gain_rate_limit:
      K: 0.405
      damping_ratio: 0.15
    fixed_gains:
      K: 448.1
      damping_ratio: 2.0
    gains: fixed
  env_wrapper:
  - impedance_gym.policies.ResidualWrapper:
      residual_scale: 0.2
      gain_origin: middle
  - impedance_gym.policies.shaping.SuccessBonus:
      bonus: 20.0
      hold_rate: 0.5
  - impedance_gym.policies.gain_smoothing.GainSmoothing:
      alpha: 0.3
  learning_rate: 0.0003
  buffer_size: 300000
  batch_size: 256
  learning_starts: 0
  ent_coef: auto_0.05
  target_entropy: 0.0
  use_sde: true
  sde_sample_freq: -1
  gamma: 0.98
  tau: 0.02
  train_freq: 32
  gradient_steps: 32
  policy_kwargs: dict(net_arch=[64, 64], layer_norm=True)
run:
  eval_freq: 10000
  n_eval_episodes: 30
  checkpoint_freq: 25000
  keep_checkpoints: 2
  torch_threads: 1
  device: cpu
  vec_env: dummy
  processes: 2
  demo_episodes: 20
  demo_ratio: 0.5
hyperparams_file: train/hyperparams/UnitMass-v1/sbx_sac.yml
