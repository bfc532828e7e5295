# studies/precision_n15: navigation N=15 from the shipped current-design N=15 model (models/navigation_n15_macd.zip), the
# package's second stage (navigation_macd_finetune.yaml) at N=15 for 300k steps
# Why: on validation episodes the shipped N=15 models get as close as the scripted controllers on average but park
# 0.1-0.2 from their landmark (27% of agents at step 5, against 12%; RESULTS "coverage_time"), while the shared reward barely separates 0.15
# from 0.05 for one agent. Run as
#   python train.py --config studies/precision_n15/macd.yaml --init-from models/navigation_n15_macd.zip \
#       --out runs/precision_n15/macd --threads 1 --no-progress
env: navigation
env_kwargs:
  n_agents: 15
method: macd
seed: 0
n_envs: 32
total_timesteps: 300000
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
checkpoint_freq: 100000
curriculum: null
curriculum_threshold: 0.8
normalize_reward: true
success_bonus: 10.0
torch_threads: 1
