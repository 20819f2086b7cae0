!!python/object/apply:collections.OrderedDict
- - - batch_size
    - 256
  - - buffer_size
    - 300000
  - - ent_coef
    - auto
  - - env_kwargs
    - action: priorities
  - - gamma
    - 0.95
  - - gradient_steps
    - 1
  - - learning_rate
    - 0.0003
  - - learning_starts
    - 5000
  - - n_envs
    - 1
  - - n_timesteps
    - 100000.0
  - - normalize
    - gamma: 0.95
      norm_obs: true
      norm_reward: true
  - - policy
    - MlpPolicy
  - - policy_kwargs
    - net_arch:
      - 256
      - 256
      use_sde: false
  - - tau
    - 0.005
  - - train_freq
    - 1
