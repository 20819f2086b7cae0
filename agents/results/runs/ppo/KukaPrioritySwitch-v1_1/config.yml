algo: ppo
env_id: ghc_gym/KukaPrioritySwitch-v1
env_kwargs:
  timestep: 0.004
  control_substeps: 25
  max_episode_steps: 500
seed: 1
n_envs: 2
total_timesteps: 300000
max_episode_steps: null
eval_freq: 50000
eval_episodes: 3
checkpoint_freq: 0
conf_file: agents/hyperparams/ppo.yml
hyperparams:
  policy: MlpPolicy
  normalize:
    norm_obs: true
    norm_reward: true
  n_steps: 512
  batch_size: 128
  n_epochs: 10
  gamma: 0.95
  gae_lambda: 0.95
  learning_rate: 0.0003
  clip_range: 0.2
  ent_coef: 0.01
  max_grad_norm: 0.5
  policy_kwargs:
    net_arch:
      pi:
      - 256
      - 256
      vf:
      - 256
      - 256
  env_wrapper:
  - ghc_gym.envs.HierarchyActions:
      hierarchies:
      - 1>2>3
      - 1>3>2
      - 2>1>3
      - 2>3>1
      - 3>1>2
      - 3>2>1
      - 1>3
      - 2>3
      transition_time: 0.1
device: cpu
progress_bar: false
verbose: 1
