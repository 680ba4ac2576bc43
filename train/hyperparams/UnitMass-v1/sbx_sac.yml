# sbx SAC on impedance_gym/UnitMass-v1 (issue 24): the off-policy default, RLPD-style, the cheap check of the
# arm tasks' configuration (sbx_sac.yml of PegInHole-v1, Wipe-v1, Door-v0): sbx (SB3's API in JAX), 64x64
# networks, 32 updates fused per train call, a LayerNorm critic. Update-to-data 1: one env (in this process:
# pure numpy, pipes would cost more) x train_freq 32 = 32 env steps per call of 32 updates.
# Demonstrations (run.demo_episodes, train.demonstrations): 20 episodes of the task's scripted baseline
# (UnitMassGuardedPress) at the fixed gains seed the replay buffer; every update's batch is half
# demonstrations, half online data (run.demo_ratio 0.5). Residual learning on that baseline (ResidualWrapper,
# gain_origin fixed, x0.2): a demonstration is the zero residual. sbx's initial actor is near zero, not at it:
# its deterministic actions (|a| <= 0.09) returned -946 on an episode where the zero residual returned -49, and
# the variable_kd run's first training episodes returned about -900 (docs/training.md). learning_starts 0: no
# uniform-random warm-up. gamma and tau as UnitMass-v0's sac.yml.
# Session 11 (docs/training.md, "why it did not learn"): gain_origin middle, since 'fixed' is flat for a >= 0 at
# the fixed zeta 2 (its bound), so the critic had no gradient in half the zeta action; and SuccessBonus (20 once
# at success, 0.5 per step times the hold fraction), since the force term pays ~0.96 of itself to a press whose
# ripple fails the hold. Demonstrations under 'middle': the zero trajectory residual, the fixed gains encoded.
# Seed 0, 200k steps: variable_kd 0.23 [0.16, 0.29] success against the fixed side's 0.08 [0.04, 0.13] (n = 150).
# Seed 1, 200k steps: variable_kd 0.06 [0.03, 0.10] (a local optimum at the lowest K* in contact): 1 of 2 seeds.
# Session 12 (docs/training.md, "a filter on the gain actions"): the agents' contact gains changed from step to
# step with the aliased force reading, and each change broke the hold; the same agent with its contact gains held
# constant succeeded on 0.90-0.95 of 20 episodes. So: GainSmoothing(alpha 0.3) on the gain actions (a no-op for the
# fixed side), the env's gain_rate_limit (K* by at most x1.5, zeta by 0.15 per step), exploration noise held per
# 32-step collection (sbx's use_sde with sde_sample_freq -1) and a target entropy of 0 (wider noise).
# The campaign at 200k env steps (docs/results.md, unitmass_v1_sbx): variable_kd 0.95 / 0.91 / 0.61 success against
# fixed 0.08 / 0.06 / 0.07 (n = 150 each), 95 / 90 / 58 % of the oracle's gap.
# hyperparams: one rl-zoo3 entry; run: impedance-gym train's own settings, in environment steps summed over the envs.
hyperparams:
  n_timesteps: 300000
  policy: MlpPolicy
  n_envs: 1
  normalize: dict(norm_obs=True, norm_reward=False)
  env_kwargs:
    gain_rate_limit:
      K: 0.405
      damping_ratio: 0.15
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
  use_sde: True
  sde_sample_freq: -1
  gamma: 0.98
  tau: 0.02
  train_freq: 32
  gradient_steps: 32
  policy_kwargs: dict(net_arch=[64, 64], layer_norm=True)
run:
  eval_freq: 25000
  n_eval_episodes: 30
  checkpoint_freq: 25000
  vec_env: dummy
  demo_episodes: 20
  demo_ratio: 0.5
