# PPO on impedance_gym/Wipe-v1: the default algorithm of this env (default: true), PegInHole-v1's ppo.yml
# (residual learning on the task's scripted wiper, WipeNominalSweep, x0.2; 2 subprocess envs; the zero gain
# action at the env's fixed gains, gain_origin: fixed; target_kl 0.02 and reward normalisation; 10 evaluation
# episodes every 50 000 steps) with a smaller initial exploration noise: log_std_init -3.0 (std 0.05 in unit
# action coordinates) instead of -1.5 (0.22). Measured (session 6, 4 episodes per cell, Gaussian noise on the
# residual action at the oracle's best fixed gains 1500/1500/400 N/m, zeta 1.5): at std 0.22 the fragile table
# broke in 4 of 4 episodes with variable_kd and 3 of 4 with fixed gains, within 30-166 steps; at 0.08 in 4 of 4
# (variable_kd) and 0 of 4 (fixed); at 0.05 in 0 of 4 (variable_kd). PegInHole-v1 at std 0.22 broke its part in
# almost every training episode and learned nothing (docs/results.md). The probe was too small: in the 300k-step
# campaign runs at std 0.05, 42 % (variable_kd) and 35 % (fixed) of the training episodes still broke the table,
# PPO kept the std at 0.05, and neither side learned (docs/results.md, Wipe-v1). Not yet a good default.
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
        residual_scale: 0.2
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
