# sbx SAC on impedance_gym/FeederInsert-v0 (issues 24, 27): PegInHole-v1's sbx_sac.yml, not tuned on this task; the residual
# runs on the task's force-aware scripted baseline (FeederGuardedInsert), in the task's default gains mode.
# PegInHole-v1's notes follow.
#   sbx SAC on impedance_gym/PegInHole-v1 (issue 24): the off-policy default, RLPD-style. sbx (SB3's API in JAX) with
#   64x64 networks and 32 updates fused per train call, the only learner `impedance-gym bench --learner` found
#   keeping up with an arm env at one update per env step (docs/training.md); a LayerNorm critic (RLPD).
#   Update-to-data 1: 2 subprocess envs x train_freq 16 = 32 env steps per call of 32 updates.
#   Demonstrations (run.demo_episodes, train.demonstrations): 20 episodes of the task's scripted baseline at
#   the fixed gains seed the replay buffer and every update's batch is half demonstrations, half online
#   data (run.demo_ratio 0.5). Residual learning on the same baseline (ResidualWrapper, gain_origin fixed, x0.05
#   as ppo.yml): the zero action is the baseline at the fixed gains, so a demonstration is the zero residual. sbx's
#   initial actor is near zero, not at it (on UnitMass-v1 it cost the learned side its first ~5k steps, see
#   docs/training.md). learning_starts 0: no uniform-random warm-up (it would put
#   random gains in front of the learned side; the policy's initial std is 0.05, sbx's log_std_init -3).
#   hyperparams: one rl-zoo3 entry; run: impedance-gym train's own settings, in environment steps summed over the envs.
hyperparams:
  n_timesteps: 300000
  policy: MlpPolicy
  n_envs: 2
  normalize: dict(norm_obs=True, norm_reward=False)
  env_wrapper:
    - impedance_gym.policies.ResidualWrapper:
        residual_scale: 0.05
        gain_origin: fixed
  learning_rate: 0.0003
  buffer_size: 300000
  batch_size: 256
  learning_starts: 0
  ent_coef: auto_0.05
  gamma: 0.99
  tau: 0.005
  train_freq: 16
  gradient_steps: 32
  policy_kwargs: dict(net_arch=[64, 64], layer_norm=True)
run:
  eval_freq: 25000
  n_eval_episodes: 10
  checkpoint_freq: 25000
  demo_episodes: 20
  demo_ratio: 0.5
