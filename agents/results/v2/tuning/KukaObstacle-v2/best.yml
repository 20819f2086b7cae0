ghc_gym/KukaObstacle-v2:
  n_envs: 2
  n_timesteps: 300000.0
  policy: MlpPolicy
  normalize:
    norm_obs: true
    norm_reward: true
  env_kwargs: {}
  n_steps: 256
  batch_size: 256
  n_epochs: 20
  gamma: 0.9992497166585859
  gae_lambda: 0.9064152251347236
  learning_rate: 0.00027193435004999896
  clip_range: 0.4
  ent_coef: 0.004049645900650199
  max_grad_norm: 0.9995837212432378
  policy_kwargs: 'dict(net_arch={''pi'': [256, 256], ''vf'': [256, 256]}, activation_fn=nn.ReLU)'
