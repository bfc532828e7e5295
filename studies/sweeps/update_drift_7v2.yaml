# Why MACD-RL's update takes steps far larger than TRANSFER's at a new team size, and whether PPO's own guard holds
# them. studies/update_drift.py measured the first updates of Table II's 7v2 MACD-RL seed-0 cell (its 5v2 start,
# the cell's config and seed, cognitions replayed): approx_kl 0.88 in the first update with the VAE loss, 0.03
# without it (cd_coef 0), and 1.00 with cd_coef 0.01, a fifth of the weight: Adam's steps do not scale with a
# loss's weight, so the VAE moves the posterior and encoder that the policy reads at the optimiser's pace whatever
# beta4 is, and PPO's clip cannot hold a change no policy term causes. SB3's target_kl stops an update's epochs
# when a minibatch's approx_kl passes 1.5 x target_kl, whatever moved the policy. This runs the cell with
# target_kl 0.03 for both methods (TRANSFER's updates reach at most 0.017, so it should rarely bind there), 200k
# steps from the same 5v2 starts; controls: the Table II cells (no target_kl) and the cognition_noise probe.
#   python train.py --sweep studies/sweeps/update_drift_7v2.yaml --workers 1 --threads 1
name: update_drift_7v2
methods: [macd, transfer]
seeds: [0]
pick_episodes: 300
defaults:
  env: predator_prey
  config: predator_prey_{method}.yaml
  env_kwargs: {prey_policy: evade}
  timesteps: 200000
cells:
  - name: pp7v2_targetkl
    team: 7v2
    init_from: models/wip/probe_starts/pp5v2_{method}_s0.zip
    # ran before predator_prey_macd.yaml clipped f on its own: the one global clip, as the Table II cell
    algo_kwargs: {store_cognition_noise: true, target_kl: 0.03, separate_gate_clip: false}
  # What the first updates pointed to instead (studies/update_drift.py): f's threshold gradient (412 at the first
  # update) held the global clip, so every other gradient was scaled by about 1/800; with f frozen, or without the
  # clip, approx_kl was 0.010 like TRANSFER's. This cell clips f on its own (separate_gate_clip; MACD-RL only: the
  # other methods have no f, and their updates are bit-identical with the flag).
  - name: pp7v2_gateclip
    team: 7v2
    methods: [macd]
    init_from: models/wip/probe_starts/pp5v2_{method}_s0.zip
    algo_kwargs: {store_cognition_noise: true, separate_gate_clip: true}
