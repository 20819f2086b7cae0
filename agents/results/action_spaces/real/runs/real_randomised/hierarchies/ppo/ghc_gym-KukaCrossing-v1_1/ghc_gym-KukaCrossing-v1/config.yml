!!python/object/apply:collections.OrderedDict
- - - batch_size
    - 128
  - - clip_range
    - 0.2
  - - ent_coef
    - 0.0005623378905943369
  - - env_kwargs
    - action: hierarchies
      control_substeps: 25
      mass_mismatch: 0.3
      max_episode_steps: 200
      preset: real
      q_noise: 0.001
      transition_time: 0.1
      v_noise: 0.01
  - - gae_lambda
    - 0.95
  - - gamma
    - 0.975
  - - learning_rate
    - 0.0002981762593291769
  - - max_grad_norm
    - 0.5
  - - n_envs
    - 2
  - - n_epochs
    - 10
  - - n_steps
    - 2048
  - - n_timesteps
    - 1000000.0
  - - normalize
    - gamma: 0.975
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
