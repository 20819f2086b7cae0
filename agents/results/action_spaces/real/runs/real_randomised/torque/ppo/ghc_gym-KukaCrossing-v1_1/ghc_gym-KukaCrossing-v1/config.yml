!!python/object/apply:collections.OrderedDict
- - - batch_size
    - 256
  - - clip_range
    - 0.2
  - - ent_coef
    - 0.005347084697914041
  - - env_kwargs
    - action: torque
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
    - 0.95
  - - learning_rate
    - 0.00018516618774992602
  - - max_grad_norm
    - 0.5
  - - n_envs
    - 2
  - - n_epochs
    - 10
  - - n_steps
    - 1024
  - - n_timesteps
    - 1000000.0
  - - normalize
    - gamma: 0.95
      norm_obs: true
      norm_reward: true
  - - policy
    - MlpPolicy
  - - policy_kwargs
    - log_std_init: 0.0
      net_arch:
        pi:
        - 256
        - 256
        vf:
        - 256
        - 256
