# PPO on impedance_gym/PegInHole-v0: the default algorithm of this env (default: true), as residual learning on the
# task's scripted baseline (impedance_gym.policies.ResidualWrapper, x0.2), like sac.yml; the policy starts
# near the zero residual (log_std_init -1.5: std 0.22 in unit action coordinates).
# Why PPO (issue #11; docs/training.md): its update is cheap per env step (5-11 % of the wall-clock here).
# Vectorisation (issue #11): 8 envs in 2 processes (run.vec_env: sharded; 4 envs step in this process while
# 4 step in one worker; impedance_gym.train.sharded_vec_env). n_steps 128 x 8 envs keeps the rollout of
# 1024 steps and the 80 minibatch updates per rollout of the former 2 subprocess envs x 512.
# bench --train --train-steps 6000 on 2 idle vCPUs (session 8, 05:05 UTC; docs/training.md):
# 0.90x (variable_kd) and 0.93x (fixed) one env process, 323-335 training steps/s, learner 8-12 %
# (0.70x and 0.89x in a first run with a sparser env probe). The former default, 2 subprocess envs, gave
# 0.46-0.62x in the same session (one CPU hand-off per env step).
# hyperparams: one rl-zoo3 entry (python -m rl_zoo3.train reads it through impedance_gym.train.zoo_ppo).
# run: impedance-gym train's own settings, in environment steps summed over the envs.
default: true
hyperparams:
  n_timesteps: 1000000
  policy: MlpPolicy
  n_envs: 8
  normalize: dict(norm_obs=True, norm_reward=False)
  env_wrapper:
    - impedance_gym.policies.ResidualWrapper:
        residual_scale: 0.2
  n_steps: 128
  batch_size: 128
  n_epochs: 10
  gamma: 0.99
  gae_lambda: 0.95
  learning_rate: 0.0003
  clip_range: 0.2
  ent_coef: 0.0
  policy_kwargs: dict(log_std_init=-1.5, net_arch=[256, 256])
run:
  vec_env: sharded
  processes: 2
  eval_freq: 10000
  n_eval_episodes: 10
  checkpoint_freq: 20000
