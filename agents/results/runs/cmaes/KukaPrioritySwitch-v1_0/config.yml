algo: cmaes
env_id: ghc_gym/KukaPrioritySwitch-v1
env_kwargs:
  timestep: 0.004
  control_substeps: 25
  max_episode_steps: 500
seed: 0
n_envs: 1
total_timesteps: 10000000
max_episode_steps: null
eval_freq: 10000
eval_episodes: 5
checkpoint_freq: 0
conf_file: agents/hyperparams/cmaes.yml
hyperparams:
  n_basis: 10
  population: 12
  generations: 20
  episodes: 3
  sigma0: 2.0
device: cpu
progress_bar: false
verbose: 1
