algo: cmaes
env_id: ghc_gym/KukaLemniscate-v2
env_kwargs:
  action: priorities
seed: 500
n_envs: 2
total_timesteps: 10000000
max_episode_steps: null
eval_freq: 10000
eval_episodes: 5
checkpoint_freq: 0
conf_file: /work/main/ghc_gym/hyperparams/cmaes.yml
hyperparams:
  n_basis: 8
  population: 12
  generations: 40
  episodes: 3
  sigma0: 2.0
device: cpu
progress_bar: false
verbose: 1
