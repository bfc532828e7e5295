# Predator-prey 3v1 with 2 obstacles, method "transfer" (train.py --env predator_prey --method transfer).
env: predator_prey
env_kwargs:
  n_predators: 3
  n_preys: 1
  n_obstacles: 2
  max_steps: 100
method: transfer
seed: 0
n_envs: 32
total_timesteps: 600000
policy_kwargs:
  hidden_dim: 64
  cognition_dim: 16
  n_heads: 4
  n_hops: 2
  tau: 1.0
algo_kwargs:
  n_steps: 128
  batch_size: 1024
  n_epochs: 10
  learning_rate: 5.0e-4
  gamma: 0.99
  gae_lambda: 0.95
  clip_range: 0.2
  ent_coef: 0.01
  vf_coef: 0.5
  max_grad_norm: 0.5
  cd_coef: 0.05
eval_freq: 100000
eval_episodes: 50
checkpoint_freq: 250000
curriculum_threshold: 0.9
normalize_reward: true
torch_threads: 2
