# sbx CrossQ on impedance_gym/UnitMass-v1 (issue 24): the alternative off-policy learner, otherwise as
# sbx_sac.yml (demonstrations 50/50, residual on the scripted baseline, UTD 1 with 32 fused updates). CrossQ
# (Bhatt et al., ICLR 2024) has no target networks and batch-renormalised critics; sbx's defaults for it
# (learning rate 1e-3, policy_delay 3) otherwise. Not measured on this task yet.
# hyperparams: one rl-zoo3 entry; run: impedance-gym train's own settings, in environment steps summed over the envs.
hyperparams:
  n_timesteps: 300000
  policy: MlpPolicy
  n_envs: 1
  normalize: dict(norm_obs=True, norm_reward=False)
  env_wrapper:
    - impedance_gym.policies.ResidualWrapper:
        residual_scale: 0.2
        gain_origin: fixed
  learning_rate: 0.001
  buffer_size: 300000
  batch_size: 256
  learning_starts: 0
  ent_coef: auto_0.05
  gamma: 0.98
  train_freq: 32
  gradient_steps: 32
  policy_delay: 3
  policy_kwargs: dict(net_arch=[64, 64])
run:
  eval_freq: 25000
  n_eval_episodes: 30
  checkpoint_freq: 25000
  vec_env: dummy
  demo_episodes: 20
  demo_ratio: 0.5
