# CMA-ES over priority profiles (ghc-gym train --algo cmaes; not an rl-baselines3-zoo algorithm).
# Each priority parameter is a sigmoid of n_basis Gaussian RBFs over episode time. One generation
# costs population * episodes episodes; n_envs processes evaluate candidates in parallel;
# n_timesteps caps the env steps of the whole search.
ghc_gym/KukaObstacle-v1: &cmaes
  n_envs: 2
  n_timesteps: !!float 1e7
  env_kwargs: {}
  n_basis: 8
  population: 12
  generations: 40
  episodes: 3
  sigma0: 2.0

# The set-up of the PPO runs (ghc_gym/hyperparams/ppo.yml): 250 Hz control, a decision every 0.1 s,
# 500 steps (the five 10 s phases); 10 RBFs, one per 5 s.
ghc_gym/KukaPrioritySwitch-v1:
  <<: *cmaes
  n_basis: 10
  generations: 20
  env_kwargs:
    timestep: 0.004
    control_substeps: 25
    max_episode_steps: 500

ghc_gym/KukaLemniscate-v1:
  <<: *cmaes
  n_basis: 10
  env_kwargs:
    targets: paper

ghc_gym/KukaForce-v1:
  <<: *cmaes
  n_basis: 5

# The -v2 ids and KukaCrossing-v1: a profile commands continuous priorities, so CMA-ES sets the
# priority layer (the same eq. 15 transition of 0.1 s); 40 generations.
ghc_gym/KukaObstacle-v2: &cmaes_v2
  <<: *cmaes
  env_kwargs:
    action: priorities

ghc_gym/KukaPrioritySwitch-v2:
  <<: *cmaes_v2

ghc_gym/KukaPrioritySwitchRandom-v1:
  <<: *cmaes_v2

ghc_gym/KukaLemniscate-v2:
  <<: *cmaes_v2

ghc_gym/KukaForce-v2:
  <<: *cmaes_v2

ghc_gym/KukaCrossing-v1:
  <<: *cmaes_v2
