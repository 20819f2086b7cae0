# TD3 on the ghc_gym envs, in rl-baselines3-zoo's format (keys: env ids).
# 50 Hz policy: gamma 0.99 (~2 s horizon); normalized observations and rewards; Gaussian
# exploration noise of 0.1 on the [-1, 1] priority actions.
ghc_gym/KukaObstacle-v1: &td3
  n_envs: 1
  n_timesteps: !!float 5e5
  policy: MlpPolicy
  normalize:
    norm_obs: true
    norm_reward: true
  env_kwargs: {}
  noise_type: normal
  noise_std: 0.1
  learning_rate: !!float 1e-3
  buffer_size: 300000
  learning_starts: 5000
  batch_size: 256
  tau: 0.005
  gamma: 0.99
  train_freq: 1
  gradient_steps: 1
  policy_kwargs:
    net_arch: [400, 300]

ghc_gym/KukaPrioritySwitch-v1:
  <<: *td3
  n_timesteps: !!float 1e6

ghc_gym/KukaLemniscate-v1:
  <<: *td3
  n_timesteps: !!float 1e6

ghc_gym/KukaForce-v1:
  <<: *td3
  n_timesteps: !!float 3e5

# The -v2 ids and KukaCrossing-v1 (a decision every 0.1 s: gamma 0.95 is a ~2 s horizon). TD3
# acts on continuous priorities, so it sets the priority layer (the same eq. 15 transition).
ghc_gym/KukaObstacle-v2: &td3_v2
  <<: *td3
  n_timesteps: !!float 1e5
  gamma: 0.95
  env_kwargs:
    action: priorities

ghc_gym/KukaPrioritySwitch-v2:
  <<: *td3_v2

ghc_gym/KukaPrioritySwitchRandom-v1:
  <<: *td3_v2

ghc_gym/KukaLemniscate-v2:
  <<: *td3_v2

ghc_gym/KukaForce-v2:
  <<: *td3_v2

ghc_gym/KukaCrossing-v1:
  <<: *td3_v2
