# Table I of the current design (every entity in range, per-agent credit): navigation N = 15, 20, 29 for MACD-RL and
# TRANSFER, one chain from the current design's N=6 models (models/wip/current_n6: the package's navigation_<method>.yaml
# from scratch to 95% validation success, studies/design_n6), with the same config, budget and checkpoint rule for
# both methods: the package's second stage, navigation_<method>_finetune.yaml (4 epochs, learning rate 3e-4 decaying
# linearly to 0 over the cell's budget, shared reward). Chosen on validation probes (studies/design_n15_warm,
# benchmarks/RESULTS.md "design_probe"): warm-starting from N=6 learns at N=15 where 15 minutes from scratch did not
# (TRANSFER: at best 34% validation success in 20 minutes, against 0%); each agent's own matched distance as reward did
# worse (6%, then 0%); 2 epochs instead of 4 was about level per minute (30%). MACD-RL's filter has no budget
# (the monotone f alone): the filter study on validation episodes chose it at N=15 (kept 0.43, 25% validation success
# after 200k steps, against 24% holding the kept fraction at 0.5 and 17% at 0.4; benchmarks/RESULTS.md "The filter's
# trade-off on validation episodes"). The first MACD-RL N=15 cell of this chain held it at 0.4, as the study had not
# chosen yet; its record stays in studies/records/table1_current_target40/ (91.7% / 27.73 steps on 300 validation
# episodes after 4M steps, kept 0.27).
# The no-communication row (`none`: the same network, self-loops only) runs the nav15 cell with the same config,
# budget and rule, from its N=6 model trained like the others (models/wip/current_n6).
#   python train.py --sweep studies/sweeps/table1_current.yaml --workers 2      # resume: the same command
#   python evaluate.py --sweep runs/sweeps/table1_current
# A cell cut by the end of a machine continues from its newest checkpoint; checkpoints that must outlive the
# machine were committed to models/wip/table1_current/ while it ran; it has ended, every cell shipped, and the
# cells' records are kept in benchmarks/paper/table1/current/ (models/wip/README.md).
name: table1_current
methods: [macd, transfer]
seeds: [0]
pick_episodes: 300
defaults:
  env: navigation
  config: navigation_{method}_finetune.yaml
  eval_freq: 100000
  checkpoint_freq: 100000
cells:
  - name: nav15
    team: 15
    methods: [macd, transfer, none]   # the no-communication row at N=6 (its start) and N=15 only
    init_from: models/wip/current_n6/navigation_n6_{method}.zip
    timesteps: 4000000
  # The N=6 row: the chain's start fine-tuned at N=6 with the same config and rule (the start itself, trained to 95%
  # and stopped, gets 90-95% on 300 validation episodes, below the shipped first-design N=6 models; RESULTS
  # "table1_current"). A sibling of nav15, not its start: nav15 had run from the start when this cell was added.
  - name: nav6
    team: 6
    methods: [macd, transfer, none]
    init_from: models/wip/current_n6/navigation_n6_{method}.zip
    timesteps: 1000000
  - name: nav20
    team: 20
    init_from: nav15
    timesteps: 3000000
  # MACD-RL holds its kept fraction at 0.5 from N=29 on (the other methods have no filter and ignore it): without a
  # budget the filter opened up as the chain trained, keeping 0.91 of the in-range edges at N=15 and 0.991 at N=20
  # (benchmarks/RESULTS.md "filter_drift"), above the issue's target of at most 0.5 at N >= 15, so that MACD-RL was
  # TRANSFER with a VAE beside it; Table II's chains hold 0.5 for the same reason (predator_prey_macd.yaml). Set
  # before this cell ran, from the training statistics alone; N=15 and N=20 stay as they ran.
  # A restart of this cell with f's gradient clipped on its own and the cognitions' noise replayed (MACDPPO's
  # separate_gate_clip and store_cognition_noise, which at 7v2 stopped MACD-RL's collapse: benchmarks/RESULTS.md
  # "update_drift") ran under a rule set before it did: to its budget if its validation success at 200k steps was
  # at least this cell's (86%), else stopped there and this cell resumed. It got 84% / 31.9 at 100k and 72% / 37.3
  # at 200k (50 episodes) and stopped; its records are in studies/records/table1_current_gate_clip/. In navigation
  # f's gradient is small against the network's (RESULTS "update_drift"), so the one global clip does not hold it.
  # Resumed, the cell fell to 60% / 39.6 at 700k with its kept fraction at 0.28 (its plain multiplier wound up:
  # RESULTS "filter_drift"); superseded at 700k, its records in studies/records/table1_current_plain_multiplier/.
  # The budget was then chosen on validation (studies/sweeps/nav29_budget.yaml, its rule set before it ran; RESULTS
  # "nav29_budget"): from the same start, config, seed and schedule, the kept fraction held at 0.5 by a PI
  # multiplier got 86.0% mean validation success over 200k-400k steps against 78.7% without a budget. That arm's run
  # is this cell's (it continues from its 400k checkpoint).
  - name: nav29
    team: 29
    init_from: nav20
    timesteps: 3000000
    algo_kwargs: {target_kept_fraction: 0.5, lagrange_kp: 30.0, lagrange_lr: 0.05}
