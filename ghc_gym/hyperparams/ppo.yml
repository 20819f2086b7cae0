# PPO on the ghc_gym envs, in rl-baselines3-zoo's format (keys: env ids).
# The policy acts at 50 Hz: gamma 0.99 is a horizon of ~2 s; observations and rewards normalized.
# Runs unchanged with `python -m rl_zoo3.train --algo ppo --env ghc_gym/KukaObstacle-v1
# --gym-packages ghc_gym --conf-file ghc_gym/hyperparams/ppo.yml` and with `ghc-gym train --algo ppo`.
ghc_gym/KukaObstacle-v1: &ppo
  n_envs: 2
  n_timesteps: !!float 1e6
  policy: MlpPolicy
  normalize:
    norm_obs: true
    norm_reward: true
  env_kwargs: {}
  n_steps: 1024
  batch_size: 256
  n_epochs: 10
  gamma: 0.99
  gae_lambda: 0.95
  learning_rate: !!float 3e-4
  clip_range: 0.2
  ent_coef: 0.0
  max_grad_norm: 0.5
  policy_kwargs:
    net_arch:
      pi: [256, 256]
      vf: [256, 256]

# The switch env learns with a discrete choice among hierarchies at 10 Hz on 250 Hz control: the
# continuous 50 Hz set-up did not learn in 300k steps (a single 20 ms choice barely moves the arm,
# so its advantage drowns in the noise). 500 steps = the 50 s of the five 10 s phases; gamma 0.95 is
# a ~2 s horizon, the time the arm takes to settle after a switch (PD slow pole 1.6 1/s).
ghc_gym/KukaPrioritySwitch-v1:
  <<: *ppo
  n_timesteps: !!float 1e6
  env_kwargs:
    timestep: 0.004
    control_substeps: 25
    max_episode_steps: 500
  env_wrapper:
    - ghc_gym.envs.HierarchyActions:
        hierarchies: ["1>2>3", "1>3>2", "2>1>3", "2>3>1", "3>1>2", "3>2>1", "1>3", "2>3"]
        transition_time: 0.1
  n_steps: 512
  batch_size: 128
  gamma: 0.95
  ent_coef: 0.01

ghc_gym/KukaLemniscate-v1:
  <<: *ppo
  n_timesteps: !!float 2e6

ghc_gym/KukaForce-v1:
  <<: *ppo
  n_timesteps: !!float 5e5

# The -v2 ids: registered learning set-ups (a decision every 0.1 s on 250 Hz control). gamma 0.95
# is a ~2 s horizon at 10 Hz.
ghc_gym/KukaObstacle-v2: &ppo_v2
  <<: *ppo
  n_timesteps: !!float 3e5
  n_steps: 512
  batch_size: 128
  gamma: 0.95
  ent_coef: 0.01

ghc_gym/KukaPrioritySwitch-v2:
  <<: *ppo_v2

ghc_gym/KukaPrioritySwitchRandom-v1:
  <<: *ppo_v2

ghc_gym/KukaLemniscate-v2:
  <<: *ppo_v2

ghc_gym/KukaForce-v2:
  <<: *ppo_v2

ghc_gym/KukaCrossing-v1:
  <<: *ppo_v2
  n_timesteps: !!float 1e6
