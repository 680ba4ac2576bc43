# PPO on impedance_gym/Wipe-v1: the default algorithm of this env (default: true), PegInHole-v1's ppo.yml
# (residual learning on the task's scripted wiper, WipeNominalSweep; 2 envs; the zero gain action at the env's
# fixed gains, gain_origin: fixed; target_kl 0.02 and reward normalisation; 10 evaluation episodes every 50 000
# steps) with a smaller exploration: log_std_init -3.0 (std 0.05 in unit action coordinates; was -1.5, std 0.22)
# and residual_scale 0.05 on the trajectory (was 0.2). Measured (session 7, impedance-gym noise-probe,
# 30 episodes per cell at the oracle's best fixed gains 1500/1500/400 N/m, zeta 1.5): std 0.05 on the trajectory
# at x0.2 took success from 18/30 to 0/30 (5/30 broken); at x0.05, to 13/30 (0 broken). In training, x0.2 at std
# 0.05 broke the table in 35-42 % of the episodes over 300k steps and neither side learned; x0.05 broke it in
# 2-5 % over 100k steps and both sides stayed at their start (docs/results.md, Wipe-v1).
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
