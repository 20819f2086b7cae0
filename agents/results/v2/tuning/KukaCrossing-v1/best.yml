ghc_gym/KukaCrossing-v1:
  n_envs: 2
  n_timesteps: 1000000.0
  policy: MlpPolicy
  normalize:
    norm_obs: true
    norm_reward: true
  env_kwargs: {}
  n_steps: 512
  batch_size: 128
  n_epochs: 20
  gamma: 0.9921071531188588
  gae_lambda: 0.9274692225834412
  learning_rate: 0.00016579561398809173
  clip_range: 0.4
  ent_coef: 0.0008302825929079135
  max_grad_norm: 0.410686872221831
  policy_kwargs: 'dict(net_arch={''pi'': [64, 64], ''vf'': [64, 64]}, activation_fn=nn.Tanh)'
