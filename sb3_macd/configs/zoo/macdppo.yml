# rl-zoo3 hyperparameters for MACDPPO (python -m sb3_macd.zoo train ...), the values of navigation_macd.yaml /
# predator_prey_macd.yaml. rl-zoo3 builds one Gymnasium env per team here (DummyVecEnv), which is slower than
# train.py's batched VecEnv: use train.py for the paper's runs, this route for rl-zoo3's tooling.
sb3_macd/Navigation-v0:
  policy: MACDPolicy
  n_envs: 16
  n_timesteps: !!float 1e6
  n_steps: 128
  batch_size: 1024
  n_epochs: 10
  learning_rate: !!float 5e-4
  gamma: 0.99
  gae_lambda: 0.95
  clip_range: 0.2
  ent_coef: 0.01
  vf_coef: 0.5
  max_grad_norm: 0.5
  cd_coef: 0.05
  normalize: "{'norm_obs': False, 'norm_reward': True}"
  policy_kwargs: "dict(comm='cdn', hidden_dim=64, cognition_dim=16, n_heads=4, n_hops=2)"
sb3_macd/PredatorPrey-v0:
  policy: MACDPolicy
  n_envs: 16
  n_timesteps: !!float 6e5
  n_steps: 128
  batch_size: 1024
  n_epochs: 10
  learning_rate: !!float 5e-4
  gamma: 0.99
  gae_lambda: 0.95
  clip_range: 0.2
  ent_coef: 0.01
  vf_coef: 0.5
  max_grad_norm: 0.5
  cd_coef: 0.05
  normalize: "{'norm_obs': False, 'norm_reward': True}"
  policy_kwargs: "dict(comm='cdn', hidden_dim=64, cognition_dim=16, n_heads=4, n_hops=2)"
