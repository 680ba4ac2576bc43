# SAC on impedance_gym/Wipe-v0 (robosuite Panda, roughly 100-180 env steps per CPU-second per process),
# as residual learning on the task's scripted baseline (impedance_gym.policies.ResidualWrapper): the agent's
# trajectory output corrects the script's virtual-target increments (x0.2), its gain outputs set the gains.
# robosuite's SAC settings otherwise (256x256, 3e-4, batch 256, tau 0.005, gamma 0.99), with a small
# initial entropy weight, a 100k buffer (checkpoints carry it) and 2 subprocess envs for 2 cores.
# hyperparams: one rl-zoo3 entry (python -m rl_zoo3.train reads it through impedance_gym.train.zoo_sac).
# run: impedance-gym train's own settings, in environment steps summed over the envs.
hyperparams:
  n_timesteps: 30000
  policy: MlpPolicy
  n_envs: 2
  normalize: dict(norm_obs=True, norm_reward=False)
  env_wrapper:
    - impedance_gym.policies.ResidualWrapper:
        residual_scale: 0.2
  learning_rate: 0.0003
  buffer_size: 100000
  batch_size: 256
  learning_starts: 1000
  ent_coef: auto_0.05
  gamma: 0.99
  tau: 0.005
  train_freq: 1
  gradient_steps: 1
  policy_kwargs: dict(net_arch=[256, 256])
run:
  eval_freq: 5000
  n_eval_episodes: 10
  checkpoint_freq: 10000
