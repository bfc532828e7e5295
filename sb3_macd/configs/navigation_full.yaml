# Cooperative navigation, N = 6, method "full" (train.py --env navigation --method full).
# rl-zoo3 style: every key here overrides sb3_macd.training.DEFAULTS; flags of train.py override this file.
env: navigation
env_kwargs:
  n_agents: 6
method: full
seed: 0
n_envs: 32
total_timesteps: 8000000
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
curriculum: [3, 6]  # TRANSFER-style: N=3 until 80% evaluation success, then N=6
curriculum_threshold: 0.8
# `python train.py` ends by itself once validation success at N=6 reaches 95% (else at total_timesteps)
stop_success: 0.95
normalize_reward: true
success_bonus: 10.0
torch_threads: 2
