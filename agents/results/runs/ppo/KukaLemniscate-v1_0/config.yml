algo: ppo
env_id: ghc_gym/KukaLemniscate-v1
env_kwargs: {}
seed: 0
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
  n_steps: 1024
  batch_size: 256
  n_epochs: 10
  gamma: 0.99
  gae_lambda: 0.95
  learning_rate: 0.0003
  clip_range: 0.2
  ent_coef: 0.0
  max_grad_norm: 0.5
  policy_kwargs:
    net_arch:
      pi:
      - 256
      - 256
      vf:
      - 256
      - 256
device: cpu
progress_bar: false
verbose: 1
