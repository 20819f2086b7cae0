!!python/object/apply:collections.OrderedDict
- - - batch_size
    - 128
  - - clip_range
    - 0.2
  - - ent_coef
    - 0.01
  - - env_kwargs
    - {}
  - - gae_lambda
    - 0.95
  - - gamma
    - 0.95
  - - learning_rate
    - 0.0003
  - - max_grad_norm
    - 0.5
  - - n_envs
    - 2
  - - n_epochs
    - 10
  - - n_steps
    - 512
  - - n_timesteps
    - 300000.0
  - - normalize
    - gamma: 0.95
      norm_obs: true
      norm_reward: true
  - - policy
    - MlpPolicy
  - - policy_kwargs
    - net_arch:
        pi:
        - 256
        - 256
        vf:
        - 256
        - 256
