# Time to quality, the new recipe's candidate at N=15 (T15): today's fine-tune config with the T6 candidate's changes.
# Cooperative navigation, N = 6, method "transfer": second stage, fine-tuning a model trained with navigation_transfer.yaml.
#   python train.py --init-from runs/navigation_n6_transfer/best_model.zip --config sb3_macd/configs/navigation_transfer_finetune.yaml
# Stronger time pressure (gamma 0.97 instead of 0.99), a learning rate decaying linearly to 0 and half the entropy
# bonus: the first stage learns to succeed; this one mostly shortens the episodes.
env: navigation
env_kwargs:
  n_agents: 6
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
  batch_size: 512  # twice the gradient steps of 1024 at about the same update cost
  n_epochs: 4  # as navigation_<method>.yaml (RESULTS.md, "The recipe"); the shipped N=6 models' stages 2-3 ran 10
  learning_rate: lin_3.0e-4
  gamma: 0.97
  gae_lambda: 0.95
  clip_range: 0.2
  ent_coef: 0.005
  vf_coef: 0.5
  max_grad_norm: 0.5
  cd_coef: 0.05
eval_freq: 50000  # the threshold is seen sooner
eval_episodes: 50
checkpoint_freq: 250000
curriculum: null  # already at N=6
curriculum_threshold: 0.8
normalize_reward: true
success_bonus: 10.0
torch_threads: 2
