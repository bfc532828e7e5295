# Cooperative navigation, N = 6, method "macd" (train.py --env navigation --method macd).
# rl-zoo3 style: every key here overrides sb3_macd.training.DEFAULTS; flags of train.py override this file.
env: navigation
env_kwargs:
  n_agents: 6
method: macd
seed: 0
n_envs: 32
total_timesteps: 6000000  # the learning rate reaches 0 here (the schedule is over this budget)
policy_kwargs:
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
  # The edges' gradient moves f only, never the cognitions (benchmarks/RESULTS.md, "The recipe").
  detach_kl: true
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
  # The VAE's prior term at 0.1 (a beta-VAE): at 1 every posterior collapsed onto the prior within 400k steps
  # (prior KL 0.0003, in-range KL 0.0000), and the filter read numerical noise (RESULTS.md, "The recipe").
  cd_kl_weight: 0.1
  # Communication budget: a Lagrange multiplier holds the expected messages per agent per step at most at 2.5
  # (never binding at N=3, where an agent has at most 2 others in range; about 0.6 of the candidates at N=6).
  target_kept_fraction: null
  target_messages: 2.5
  lagrange_lr: 0.5
  comm_coef: 0.0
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
