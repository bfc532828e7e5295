env: predator_prey
env_kwargs:
  # the first design's observation slots (these defaults changed)
  k_predators: 3
  k_preys: 2
  k_obstacles: 2
  n_predators: 7
  n_preys: 4
  n_obstacles: 2
  max_steps: 100
method: transfer
seed: 0
n_envs: 32
total_timesteps: 600000
policy_kwargs:
  # the first design: a flat observation MLP and one pooled team value
  critic: team
  obs_layout: null
  hidden_dim: 64
  cognition_dim: 16
  n_heads: 4
  n_hops: 2
  tau: 1.0
algo_kwargs:
  n_steps: 128
  batch_size: 1024
  n_epochs: 10
  learning_rate: 0.0005
  gamma: 0.99
  gae_lambda: 0.95
  clip_range: 0.2
  ent_coef: 0.01
  vf_coef: 0.5
  max_grad_norm: 0.5
  cd_coef: 0.05
  ratio_mode: joint
eval_freq: 100000
eval_episodes: 50
checkpoint_freq: 250000
curriculum: null
curriculum_threshold: 0.9
normalize_reward: true
success_bonus: 0.0
coverage_bonus: 0.0
torch_threads: 1
