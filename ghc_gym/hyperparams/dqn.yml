# DQN on the ghc_gym envs through HierarchyActions: the action picks one of the strict orders of
# the three tasks or a deletion of the first or second task, reached along eq. 15 in 0.1 s.
# rl-baselines3-zoo's format (keys: env ids). 50 Hz policy: gamma 0.99 (~2 s horizon).
ghc_gym/KukaObstacle-v1: &dqn
  n_envs: 1
  n_timesteps: !!float 5e5
  policy: MlpPolicy
  normalize:
    norm_obs: true
    norm_reward: true
  env_kwargs: {}
  env_wrapper:
    - ghc_gym.envs.HierarchyActions:
        hierarchies: ["1>2>3", "1>3>2", "2>1>3", "2>3>1", "3>1>2", "3>2>1", "1>3", "2>3"]
        transition_time: 0.1
  learning_rate: !!float 1e-4
  buffer_size: 100000
  learning_starts: 5000
  batch_size: 64
  gamma: 0.99
  train_freq: 4
  gradient_steps: 1
  target_update_interval: 1000
  exploration_fraction: 0.1
  exploration_final_eps: 0.05
  policy_kwargs:
    net_arch: [256, 256]

ghc_gym/KukaPrioritySwitch-v1:
  <<: *dqn
  n_timesteps: !!float 1e6

ghc_gym/KukaLemniscate-v1:
  <<: *dqn
  n_timesteps: !!float 1e6

ghc_gym/KukaForce-v1:
  <<: *dqn
  n_timesteps: !!float 3e5

# The -v2 ids and KukaCrossing-v1 register the hierarchy layer DQN acts on: no wrapper. A
# decision every 0.1 s: gamma 0.95 is a ~2 s horizon.
ghc_gym/KukaObstacle-v2: &dqn_v2
  <<: *dqn
  n_timesteps: !!float 3e5
  gamma: 0.95
  env_wrapper: null

ghc_gym/KukaPrioritySwitch-v2:
  <<: *dqn_v2

ghc_gym/KukaPrioritySwitchRandom-v1:
  <<: *dqn_v2

ghc_gym/KukaLemniscate-v2:
  <<: *dqn_v2

ghc_gym/KukaForce-v2:
  <<: *dqn_v2

ghc_gym/KukaCrossing-v1:
  <<: *dqn_v2
