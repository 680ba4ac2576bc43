# PPO on impedance_gym/FeederInsert-v0: the default algorithm of this env (default: true), PegInHole-v1's ppo.yml
# (residual learning on the task's scripted baseline, the force-aware FeederGuardedInsert, x0.05, log_std_init -3;
# 2 subprocess envs; the zero gain action at the env's fixed gains, gain_origin: fixed), unchanged but for the
# evaluation cadence: 80-step episodes, so 10 evaluation episodes every 50 000 steps cost about 2 % of a 1M-step
# run. The task's default gains mode is variable_full (the lateral M* is the lever at 15 Hz, see the env's spec):
# the action has 24 entries (6 trajectory, 6 K*, 6 zeta, 6 M*). Not yet tuned on this task (issue 27 shipped it
# for issue "Sample-efficient learning").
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
