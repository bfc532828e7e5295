# Table II of the current design (every entity in range, each predator its own reward and value): predator-prey 3v1,
# 5v2, 7v2, 7v4 for MACD-RL, TRANSFER and "none" (the same network, self-loops only), three training seeds each, one
# chain per method and seed (3v1 from scratch, then each team from the one before), the package's
# predator_prey_<method>.yaml and 600k steps a cell for every method. The prey is the one studies/sweeps/prey_choice.yaml
# chose on validation episodes before any cell here ran (studies/prey_choice.py, RESULTS "prey_choice"): "evade", on
# which no communication needs significantly more steps than TRANSFER at 3v1 (20.80 against 18.55) and 7v2 (17.04
# against 15.74); on the default fleeing prey it does not (16.73 / 16.55, 13.50 / 13.18). MACD-RL's filter holds
# the kept fraction at 0.5 (predator_prey_macd.yaml says why: without a budget the filter kept every edge at 3v1);
# the first MACD-RL 3v1 cell, run without a budget, is kept in studies/records/table2_current_nobudget/.
# MACD-RL's cells run with f's gradient clipped on its own and the cognitions' noise replayed (predator_prey_macd.yaml:
# separate_gate_clip, store_cognition_noise). Its first chain, 3v1 to 7v2 with one global clip (which f's gradient
# held, so that MACD-RL collapsed at 7v2: benchmarks/RESULTS.md "update_drift"), is kept in
# studies/records/table2_current_global_clip/ and trained again from 3v1; the other methods have no f and their
# updates are bit-identical with or without the flags, so their cells stand.
# The tables: python evaluate.py --sweep runs/sweeps/table2_current (mean +- std over seeds, Welch's test over the
# pooled episodes, marks against TRANSFER); the shipped zip of a cell is seed 0's.
#   python train.py --sweep studies/sweeps/table2_current.yaml --workers 2 --threads 1     # resume: the same command
name: table2_current
methods: [macd, transfer, none]
seeds: [0, 1, 2]
pick_episodes: 300
defaults:
  env: predator_prey
  config: predator_prey_{method}.yaml
  env_kwargs: {prey_policy: evade}
  timesteps: 600000
cells:
  - name: pp3v1
    team: 3v1
  - name: pp5v2
    team: 5v2
    init_from: pp3v1
  - name: pp7v2
    team: 7v2
    init_from: pp5v2
  - name: pp7v4
    team: 7v4
    init_from: pp7v2
