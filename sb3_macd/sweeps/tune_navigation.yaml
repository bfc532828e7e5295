# Hyperparameter search for MACD-RL on navigation N=6 (curriculum 3 -> 6), on Ray Tune: Optuna's TPE proposes,
# ASHA stops trials whose evaluation success (validation seeds) lags at 250k, 750k, ... steps.
#   python train.py --tune sb3_macd/sweeps/tune_navigation.yaml --trials 16 --workers 2
# writes runs/tune/tune_navigation/best_config.yaml, which python train.py --config reads.
name: tune_navigation
seed: 0
cell:
  env: navigation
  method: macd
  config: navigation_macd.yaml
  curriculum: [3, 6]
  timesteps: 2000000
  eval_freq: 125000
space:
  algo_kwargs.learning_rate: {loguniform: [1.0e-4, 1.0e-3]}
  algo_kwargs.n_epochs: {choice: [4, 10]}
  algo_kwargs.batch_size: {choice: [512, 1024, 2048]}
  algo_kwargs.n_steps: {choice: [64, 128, 256]}
  algo_kwargs.ent_coef: {loguniform: [1.0e-3, 3.0e-2]}
  algo_kwargs.target_kept_fraction: {uniform: [0.3, 0.6]}
asha: {grace_period: 250000, reduction_factor: 3}
