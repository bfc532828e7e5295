# Does replaying the cognitions' noise in the update change how MACD-RL learns? benchmarks/ratio_at_rest.py found
# that MACDPPO's update drew fresh cognitions (mu + sigma * eps, which the SCN reads), so PPO's ratio was off 1 at
# unchanged weights; MACDPPO(store_cognition_noise=True) replays the rollout's eps. Table II's 7v2 MACD-RL seed-0
# cell (table2_current.yaml), which ran without it, fell from 15.64 steps (its 5v2 start, zero-shot at 7v2, 100
# validation episodes) to 94% / 33.7 at 100k and recovered to 100% / 19.2 at 600k, while TRANSFER and no
# communication stayed at 16-17 and its approx_kl reached 1.17 (TRANSFER's at most 0.017). This runs the same cell,
# the same start, config and seed, with the flag on, for its first 200k steps: the original cell's evaluations at
# 100k and 200k (validation, 50 episodes) are the control. MACD-RL only: the flag is MACD-RL's update, TRANSFER has
# no random input (its ratio at rest is 1).
#   python train.py --sweep studies/sweeps/cognition_noise_7v2.yaml --workers 1 --threads 1
name: cognition_noise_7v2
methods: [macd]
seeds: [0]
pick_episodes: 300
defaults:
  env: predator_prey
  config: predator_prey_{method}.yaml
  env_kwargs: {prey_policy: evade}
  timesteps: 200000
cells:
  - name: pp7v2_replay
    team: 7v2
    init_from: models/wip/probe_starts/pp5v2_macd_s0.zip
    # ran before predator_prey_macd.yaml clipped f on its own: the one global clip, as the Table II cell
    algo_kwargs: {store_cognition_noise: true, separate_gate_clip: false}
