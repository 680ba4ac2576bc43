# PPO on impedance_gym/PegInHole-v1: the default algorithm of this env (default: true), PegInHole-v0's ppo.yml
# (residual learning on the task's scripted baseline, PegAlignAndDescendV1, x0.2; 2 subprocess envs) with the
# zero gain action at the env's fixed gains (gain_origin: fixed; v0: the middle of the bounds, which breaks
# v1's part within ~50 steps), so a gain-learning agent starts where the fixed-gain agent of the same
# fixed_gains is, and with fewer evaluations: 10 episodes every 50 000 steps (v0: every 10 000), so that the single-process evaluation
# costs about 3 % of a 1M-step run rather than 15 % (170-step episodes). Unlike v0's, it stops an update's
# epochs at target_kl 0.02 and normalises the reward: with v0's settings a 500k-step run on v1 had an
# approx_kl of 0.14-14 per update (clip fraction 0.6-0.85), its evaluations falling from 30 % success at 50k
# steps to 0 % at 300k; a broken part pays a step of up to -300 (the worst stable rate for what it cuts off).
# Session 7: Wipe-v1's smaller exploration, log_std_init -3.0 (std 0.05; was -1.5, std 0.22) and residual_scale
# 0.05 (was 0.2). Measured (impedance-gym noise-probe, 30 episodes per cell, fixed gains
# 500/500/2500 N/m, zeta 1.5, variable_kd): with std 0.22 on the whole action the part broke in 30/30 episodes at
# x0.2 and 15/30 at x0.05; with std 0.05, in 7/30 at either scale, as without noise (8/30). The 300k-step campaign
# runs at std 0.22 and x0.2 learned nothing on either side (docs/results.md, PegInHole-v1); at these settings
# 100k-step runs x 3 seeds per gains mode did not collapse and stayed at or a little below their start.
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
