# PPO on impedance_gym/PegInHole-v0: the default algorithm of this env (default: true), as residual learning on the
# task's scripted baseline (impedance_gym.policies.ResidualWrapper, x0.2), like sac.yml; the policy starts
# near the zero residual (log_std_init -1.5: std 0.22 in unit action coordinates).
# Why PPO (issue #11; docs/training.md): its update is cheap per env step (5-11 % of the wall-clock here).
# Measured on PegInHole-v0 (variable_kd, 2 cores shared with other jobs, load average 6-10, one run, one
# env process probed in the same run): PPO with 2 subprocess envs trained at 0.92x the steps/s of one env
# process (learner 4 % of the wall-clock); sac.yml at 0.37x (learner 64 %); SAC with 4 env steps per 2
# gradient steps at 0.60x (48 %). `impedance-gym bench --train` measures every task and gains mode:
# bench --train (default config, same run, load 4.6-8): 0.85-1.00x one env process except 0.60x in one run (variable_kd),
# learner 6-11 %. Run 3 (19:51-19:57 UTC), load 1.1-3.1,
# nearly 2 free cores: 1.10x (variable_kd) and 1.09x (fixed), learner 8 %; CPU per training step 1.35-1.37x a
# random-action env step. The rise is the low load's: at load 3.6-4.5 it was 0.60-0.81x
# (docs/training.md).
# hyperparams: one rl-zoo3 entry (python -m rl_zoo3.train reads it through impedance_gym.train.zoo_ppo).
# run: impedance-gym train's own settings, in environment steps summed over the envs.
default: true
hyperparams:
  n_timesteps: 1000000
  policy: MlpPolicy
  n_envs: 2
  normalize: dict(norm_obs=True, norm_reward=False)
  env_wrapper:
    - impedance_gym.policies.ResidualWrapper:
        residual_scale: 0.2
  n_steps: 512
  batch_size: 128
  n_epochs: 10
  gamma: 0.99
  gae_lambda: 0.95
  learning_rate: 0.0003
  clip_range: 0.2
  ent_coef: 0.0
  policy_kwargs: dict(log_std_init=-1.5, net_arch=[256, 256])
run:
  eval_freq: 10000
  n_eval_episodes: 10
  checkpoint_freq: 20000
