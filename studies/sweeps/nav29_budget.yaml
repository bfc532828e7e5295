# Which communication budget the N=29 MACD-RL cell of Table I's current chain (studies/sweeps/table1_current.yaml)
# trains with, chosen on validation episodes. That cell held the kept fraction at 0.5 with a plain Lagrange
# multiplier (lagrange_kp 0, lagrange_lr 0.5), set from training statistics alone; its multiplier wound up (8.7 at
# 300k steps, 9.1 at 400k, still 4.6 at 700k), the kept fraction overshot to 0.28 and validation success fell from
# 92% at 100k to 60% at 700k (benchmarks/RESULTS.md "filter_drift"). f's threshold integrates the multiplier's
# gradient, so an integral controller on top of it overshoots; a proportional term acts on the violation itself.
# Two arms, side by side, each with that cell's config, seed, start (its nav20 model, shipped as
# models/navigation_n20_macd.zip) and 3M-step learning-rate schedule, and only the budget changed:
#   nobudget: no budget (the monotone f alone), as the chain's N=15 and N=20 cells trained;
#   pi:       the kept fraction held at 0.5 by lambda = max(0, I + 30 (kept - 0.5)), I += 0.05 (kept - 0.5).
# The rule, set before either ran: at 400k steps (or the last point both reached), the arm with the higher mean
# validation success over its evaluations from 200k on (50 episodes each, seeds 500,000 + k) is chosen; within 2
# points, the one with fewer mean steps. The chosen arm's run folder becomes the nav29 MACD-RL cell and continues to
# the cell's budget (same config, seed, start and schedule: it is that cell's run under the chosen budget); the
# other arm's curve and the old cell's records stay in studies/records/. The old cell (kp 0) is not an arm: its
# fall after 400k is already known.
#   python train.py --sweep studies/sweeps/nav29_budget.yaml --workers 2 --threads 1
name: nav29_budget
methods: [macd]
seeds: [0]
pick_episodes: 300
defaults:
  env: navigation
  config: navigation_{method}_finetune.yaml
  team: 29
  init_from: models/navigation_n20_macd.zip
  timesteps: 3000000
  eval_freq: 100000
  checkpoint_freq: 100000
cells:
  - name: nav29_nobudget
    algo_kwargs: {target_kept_fraction: null}
  - name: nav29_pi
    algo_kwargs: {target_kept_fraction: 0.5, lagrange_kp: 30.0, lagrange_lr: 0.05}
