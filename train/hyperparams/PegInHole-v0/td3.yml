# TD3 on impedance_gym/PegInHole-v0 (robosuite Panda, roughly 100 env steps per CPU-second per process),
# as residual learning on the scripted insertion (impedance_gym.policies.ResidualWrapper, x0.2), like sac.yml.
# TD3 rather than SAC here: residual SAC (sac.yml) fell from the script's 100 % success to 0 % within 10k
# steps and had not recovered at 15k. TD3 explores with a small Gaussian noise (0.1) around a deterministic
# actor that starts at the zero action (ZeroResidualTD3Policy: the script itself), with the trajectory
# correction scaled down to x0.05 (0.5 mm per step): a first TD3 run with a random initial actor and x0.2
# output erratic actions of about ±0.5 after 5k steps and 0 % success.
# Measured with this file (seed 0): the same collapse. The first 1000 (uniformly random) steps succeed in
# most episodes, then, once the actor trains, training returns fall to about -30 and the evaluation at 5k
# steps has 0 % success (return 17 with fixed gains, -33 with variable_kd): the actor saturates towards
# actions the young critic overrates. The shipped PegInHole agents come from sac.yml instead.
# hyperparams: one rl-zoo3 entry (python -m rl_zoo3.train reads it through impedance_gym.train.zoo_td3).
# run: impedance-gym train's own settings, in environment steps summed over the envs.
hyperparams:
  n_timesteps: 30000
  policy: impedance_gym.policies.residual_td3.ZeroResidualTD3Policy
  n_envs: 2
  normalize: dict(norm_obs=True, norm_reward=False)
  env_wrapper:
    - impedance_gym.policies.ResidualWrapper:
        residual_scale: 0.05
  learning_rate: 0.0003
  buffer_size: 100000
  batch_size: 256
  learning_starts: 1000
  gamma: 0.99
  train_freq: 1
  gradient_steps: 1
  noise_type: normal
  noise_std: 0.1
  policy_kwargs: dict(net_arch=[256, 256])
run:
  eval_freq: 5000
  n_eval_episodes: 10
  checkpoint_freq: 10000
