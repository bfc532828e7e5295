# studies/design_n15_alone: navigation N=15, 20 minutes, each design change alone against both (design_n15_warm) and
# neither, for both methods; cell 'flat_agent_macd': 4 slots (the first design's observation), per-agent values and ratios (the credit change alone). The package's second-stage config at N=15 as in
# design_n15_warm, warm-started from the N=6 model of the same observation design (what does not fit starts fresh), run by
#   python train.py --config studies/design_n15_alone/flat_agent_macd.yaml --init-from models/navigation_n6_macd.zip \
#       --out runs/design_n15_alone/flat_agent_macd --threads 1 --no-progress
env: navigation
env_kwargs:
  n_agents: 15
  k_agents: 4
  k_landmarks: 4
method: macd
seed: 0
n_envs: 32
total_timesteps: 3500000
policy_kwargs:
  hidden_dim: 64
  cognition_dim: 16
  n_heads: 4
  n_hops: 2
  tau: 1.0
  edge_fn: monotone
  edge_threshold: 1.0
  kl_norm: true
  detach_kl: true
  critic: agent
  obs_layout: null
algo_kwargs:
  n_steps: 128
  batch_size: 1024
  n_epochs: 4
  learning_rate: lin_3.0e-4
  gamma: 0.97
  gae_lambda: 0.95
  clip_range: 0.2
  ent_coef: 0.005
  vf_coef: 0.5
  max_grad_norm: 0.5
  cd_coef: 0.05
  cd_kl_weight: 0.1
  target_kept_fraction: null
  lagrange_lr: 0.5
  comm_coef: 0.0
eval_freq: 50000
eval_episodes: 50
checkpoint_freq: 250000
curriculum: null
curriculum_threshold: 0.8
normalize_reward: true
success_bonus: 10.0
torch_threads: 1
max_minutes: 20
