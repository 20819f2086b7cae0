# PPO on the ghc_gym envs, in rl-baselines3-zoo's format (keys: env ids).
# The policy acts at 50 Hz: gamma 0.99 is a horizon of ~2 s; observations and rewards normalized.
# Runs unchanged with `python -m rl_zoo3.train --algo ppo --env ghc_gym/KukaObstacle-v1
# --gym-packages ghc_gym --conf-file agents/hyperparams/ppo.yml` and with `ghc-gym train --algo ppo`.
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

ghc_gym/KukaPrioritySwitch-v1:
  <<: *ppo
  n_timesteps: !!float 2e6

ghc_gym/KukaLemniscate-v1:
  <<: *ppo
  n_timesteps: !!float 2e6

ghc_gym/KukaForce-v1:
  <<: *ppo
  n_timesteps: !!float 5e5
