# The training runs of the learning set-ups' results table (agents/results/v2/README.md), as one
# sweep: ghc-gym sweep agents/sweeps/v2.yml (--list shows what has finished). Budgets are the
# shipped hyperparameter files' (ghc_gym/hyperparams/<algo>.yml): PPO 300k env steps (1M on
# KukaCrossing-v1), SAC 100k, CMA-ES 40 generations. Finished runs are copied to agents/logs/v2,
# where agents/scripts/evaluate.sh reads them (do not mix them there with agents/scripts/train.sh's
# runs of the same set-up: both would be evaluated).
log_folder: agents/logs/sweep
collect: agents/logs/v2
eval_freq: 25000
eval_episodes: 5
runs:
  - algo: ppo
    env:
      - ghc_gym/KukaObstacle-v2
      - ghc_gym/KukaCrossing-v1
      - ghc_gym/KukaPrioritySwitch-v2
      - ghc_gym/KukaPrioritySwitchRandom-v1
      - ghc_gym/KukaLemniscate-v2
      - ghc_gym/KukaForce-v2
    seeds: [0, 1, 2, 3, 4]
  - algo: sac
    env: [ghc_gym/KukaObstacle-v2, ghc_gym/KukaCrossing-v1]
    seeds: [0, 1, 2]
  - algo: cmaes
    env:
      - ghc_gym/KukaObstacle-v2
      - ghc_gym/KukaCrossing-v1
      - ghc_gym/KukaPrioritySwitch-v2
      - ghc_gym/KukaPrioritySwitchRandom-v1
      - ghc_gym/KukaLemniscate-v2
      - ghc_gym/KukaForce-v2
    seeds: [500]  # CMA-ES's fitness episodes are seeds 500-502, selection seeds
