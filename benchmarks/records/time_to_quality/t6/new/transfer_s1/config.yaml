env: navigation
env_kwargs:
  n_agents: 6
method: transfer
seed: 1
n_envs: 32
total_timesteps: 6000000
policy_kwargs:
  hidden_dim: 64
  cognition_dim: 16
  n_heads: 4
  n_hops: 2
  tau: 1.0
algo_kwargs:
  n_steps: 128
  batch_size: 512
  n_epochs: 4
  learning_rate: lin_1.0e-3
  gamma: 0.99
  gae_lambda: 0.95
  clip_range: 0.2
  ent_coef: 0.01
  vf_coef: 0.5
  max_grad_norm: 0.5
  cd_coef: 0.05
eval_freq: 50000
eval_episodes: 50
checkpoint_freq: 250000
curriculum:
- 3
- 6
curriculum_threshold: 0.8
stop_success: 0.95
stop_steps: null
max_minutes: 20.0
normalize_reward: true
success_bonus: 10.0
coverage_bonus: 0.0
uncovered_penalty: 0.0
torch_threads: 1
