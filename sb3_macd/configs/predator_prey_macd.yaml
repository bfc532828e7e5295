# Predator-prey 3v1 with 2 obstacles, method "macd" (train.py --env predator_prey --method macd).
env: predator_prey
env_kwargs:
  n_predators: 3
  n_preys: 1
  n_obstacles: 2
  max_steps: 100
method: macd
seed: 0
n_envs: 32
total_timesteps: 600000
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
  n_epochs: 10
  learning_rate: 5.0e-4
  gamma: 0.99
  gae_lambda: 0.95
  clip_range: 0.2
  ent_coef: 0.01
  vf_coef: 0.5
  max_grad_norm: 0.5
  cd_coef: 0.05
  # The VAE's prior term at 0.1 (a beta-VAE), as in navigation_macd.yaml: at 1 the posteriors collapsed onto
  # the prior and the 3v1 model's filter dropped every edge (benchmarks/RESULTS.md, "The recipe").
  cd_kl_weight: 0.1
  # The kept fraction held at 0.5. The filter study on validation episodes chose the monotone f alone (no budget)
  # by a rule that admits only settings keeping at most half of the in-range edges, measured after 200k steps
  # (kept 0.43 at navigation N=15; benchmarks/RESULTS.md, "The filter's trade-off on validation episodes"). At full
  # budgets, on validation episodes, that setting fails the rule's own condition: it kept 0.91 at N=15 after 4M
  # steps and 1.00 at predator-prey 3v1 after 600k (studies/records/table2_current_nobudget). The setting the rule
  # ranks next and that holds the condition by construction is the kept fraction held at 0.5
  # (mono_target50_fast: 24% against mono's 25% at N=15). Table I's chain, whose cells ran before this evidence,
  # keeps the monotone f alone (navigation_macd_finetune.yaml).
  target_kept_fraction: 0.5
  lagrange_lr: 0.5
  comm_coef: 0.0
  # f's gradient clipped on its own, so that the network's is clipped as TRANSFER's is (one global clip let f's
  # threshold, shared by every edge, scale every other gradient by about 1/800 and MACD-RL collapsed at 7v2), and
  # the rollout's cognitions replayed in the update (benchmarks/RESULTS.md "update_drift", "ratio_at_rest").
  store_cognition_noise: true
  separate_gate_clip: true
eval_freq: 100000
eval_episodes: 50
checkpoint_freq: 250000
curriculum_threshold: 0.9
normalize_reward: true
torch_threads: 2
