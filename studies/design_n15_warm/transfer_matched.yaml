# studies/design_n15_warm: as transfer.yaml, with each agent rewarded by its own distance in the optimal matching (reward: matched); as run by
#   python train.py --config studies/design_n15_warm/transfer_matched.yaml \
#       --init-from models/wip/current_n6/navigation_n6_transfer.zip --out runs/design_n15_warm/transfer_matched --threads 1 --no-progress
env: navigation
env_kwargs:
  n_agents: 15
  reward: matched
method: transfer
seed: 0
n_envs: 32
total_timesteps: 3500000
policy_kwargs:
  hidden_dim: 64
  cognition_dim: 16
  n_heads: 4
  n_hops: 2
  tau: 1.0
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
eval_freq: 50000
eval_episodes: 50
checkpoint_freq: 250000
curriculum: null
curriculum_threshold: 0.8
normalize_reward: true
success_bonus: 10.0
torch_threads: 1
max_minutes: 20
