algo: sac
env_id: ghc_gym/KukaObstacle-v1
env_kwargs: {}
seed: 2
n_envs: 1
total_timesteps: 100000
max_episode_steps: null
eval_freq: 25000
eval_episodes: 5
checkpoint_freq: 0
conf_file: agents/hyperparams/sac.yml
hyperparams:
  policy: MlpPolicy
  normalize:
    norm_obs: true
    norm_reward: true
  learning_rate: 0.0003
  buffer_size: 300000
  learning_starts: 5000
  batch_size: 256
  tau: 0.005
  gamma: 0.99
  train_freq: 1
  gradient_steps: 1
  ent_coef: auto
  policy_kwargs:
    net_arch:
    - 256
    - 256
device: cpu
progress_bar: false
verbose: 1
