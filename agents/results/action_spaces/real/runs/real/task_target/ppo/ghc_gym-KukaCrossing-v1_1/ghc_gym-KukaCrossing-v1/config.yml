!!python/object/apply:collections.OrderedDict
- - - batch_size
    - 256
  - - clip_range
    - 0.2
  - - ent_coef
    - 0.0001017313173043742
  - - env_kwargs
    - action: task_target
      action_options:
        hierarchy: 3>1>2>4
        max_offset: 0.26863198728281934
      control_substeps: 5
      max_episode_steps: 1000
      preset: real
      transition_time: 0.02
  - - gae_lambda
    - 0.95
  - - gamma
    - 0.99
  - - learning_rate
    - 0.0005970680422905827
  - - max_grad_norm
    - 0.5
  - - n_envs
    - 2
  - - n_epochs
    - 10
  - - n_steps
    - 256
  - - n_timesteps
    - 1000000.0
  - - normalize
    - gamma: 0.99
      norm_obs: true
      norm_reward: true
  - - policy
    - MlpPolicy
  - - policy_kwargs
    - log_std_init: -1.0
      net_arch:
        pi:
        - 256
        - 256
        vf:
        - 256
        - 256
