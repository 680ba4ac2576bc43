# PPO on impedance_gym/Polish-v0: Wipe-v1's ppo.yml unchanged (residual learning on the task's force-aware
# scripted trajectory, PolishForceAware; the zero gain action at the env's fixed gains). Not tuned: Polish-v0 is a
# draft whose trade-off is not yet established (its spec, Status). Train it in gains='variable_full' (the schedule's
# lever is M*).
# hyperparams: one rl-zoo3 entry (python -m rl_zoo3.train reads it through impedance_gym.train.zoo_ppo).
# run: impedance-gym train's own settings, in environment steps summed over the envs.
default: true
hyperparams:
  n_timesteps: 1000000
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
run:
  eval_freq: 50000
  n_eval_episodes: 10
  checkpoint_freq: 50000
