!!python/object/apply:collections.OrderedDict
- - - algo
    - ppo
  - - conf_file
    - ghc_gym/hyperparams/ppo.yml
  - - device
    - cpu
  - - env
    - ghc_gym/KukaCrossing-v1
  - - env_kwargs
    - action: torque
      control_substeps: 25
      max_episode_steps: 200
      preset: real
      transition_time: 0.1
  - - eval_env_kwargs
    - null
  - - eval_episodes
    - 5
  - - eval_freq
    - 25000
  - - gym_packages
    - - ghc_gym
  - - hyperparams
    - batch_size: 256
      ent_coef: 0.005347084697914041
      gamma: 0.95
      learning_rate: 0.00018516618774992602
      n_steps: 1024
      policy_kwargs:
        log_std_init: 0.0
        net_arch:
          pi:
          - 256
          - 256
          vf:
          - 256
          - 256
  - - log_folder
    - agents/logs/action_spaces/real/torque
  - - log_interval
    - -1
  - - max_total_trials
    - null
  - - n_eval_envs
    - 1
  - - n_evaluations
    - null
  - - n_jobs
    - 1
  - - n_startup_trials
    - 10
  - - n_timesteps
    - 300000
  - - n_trials
    - 500
  - - no_optim_plots
    - false
  - - num_threads
    - 1
  - - optimization_log_path
    - null
  - - optimize_hyperparameters
    - false
  - - progress
    - false
  - - pruner
    - median
  - - sampler
    - tpe
  - - save_freq
    - -1
  - - save_replay_buffer
    - false
  - - seed
    - 0
  - - storage
    - null
  - - study_name
    - null
  - - tensorboard_log
    - agents/logs/action_spaces/real/torque/tensorboard
  - - track
    - false
  - - trained_agent
    - ''
  - - trial_id
    - null
  - - truncate_last_trajectory
    - true
  - - uuid
    - false
  - - vec_env
    - subproc
  - - verbose
    - 1
  - - wandb_entity
    - null
  - - wandb_group
    - null
  - - wandb_project_name
    - sb3
  - - wandb_tags
    - []
