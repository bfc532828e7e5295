# The stage-1 recipe of navigation N=6, method "macd", as it was before the recipe study (studies/sweeps/recipe_n6.yaml):
# the study's starting point, kept so that its cells keep their configs. The shipped config is configs/navigation_macd.yaml.
env: navigation
env_kwargs:
  # the first design's observation slots (these defaults changed)
  k_agents: 4
  k_landmarks: 4
  n_agents: 6
method: macd
seed: 0
n_envs: 32
total_timesteps: 8000000
policy_kwargs:
  # the first design: a flat observation MLP and one pooled team value
  critic: team
  obs_layout: null
  hidden_dim: 64
  cognition_dim: 16
  n_heads: 4
  n_hops: 2
  tau: 1.0
  # The cognition-difference filter (benchmarks/RESULTS.md, "The filter's trade-off"): f non-increasing in the
  # KL, with a learned threshold and slope, on log(1 + KL) normalised by its running in-range mean.
  edge_fn: monotone
  edge_threshold: 1.0
  kl_norm: true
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
  ratio_mode: joint
  # Communication budget: a Lagrange multiplier holds the expected kept fraction of in-range edges near 0.4.
  target_kept_fraction: 0.4
  lagrange_lr: 0.5
  comm_coef: 0.0
eval_freq: 100000
eval_episodes: 50
checkpoint_freq: 250000
curriculum: [3, 6]  # TRANSFER-style: N=3 until 80% evaluation success, then N=6
curriculum_threshold: 0.8
normalize_reward: true
success_bonus: 10.0
torch_threads: 2
