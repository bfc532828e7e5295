# Cooperative navigation, N = 6, method "transfer" (train.py --env navigation --method transfer).
# rl-zoo3 style: every key here overrides sb3_macd.training.DEFAULTS; flags of train.py override this file.
env: navigation
env_kwargs:
  n_agents: 6
method: transfer
seed: 0
n_envs: 32
total_timesteps: 6000000  # the learning rate reaches 0 here (the schedule is over this budget)
policy_kwargs:
  hidden_dim: 64
  cognition_dim: 16
  n_heads: 4
  n_hops: 2
  tau: 1.0
algo_kwargs:
  n_steps: 128
  batch_size: 1024
  n_epochs: 4  # the paper's Algorithm 1; twice the env-steps per second of 10 and sooner at 95% (RESULTS.md, "The recipe")
  # 1e-3 decaying linearly to 0 over the run: within 30 minutes, 94% (TRANSFER) and 84% (MACD-RL) at N=6, against 56%
  # and 60% with a constant 5e-4 (RESULTS.md, "The recipe")
  learning_rate: lin_1.0e-3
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
