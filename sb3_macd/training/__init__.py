"""Training runs: configs, run folders, evaluation during training, checkpoints, resume, warm start, curriculum.

- :mod:`~sb3_macd.training.config`: :class:`TrainConfig`, the typed settings of a run, from YAML, validated
- :mod:`~sb3_macd.training.models`: build, resume, warm-start and choose models (the checkpoint rule)
- :mod:`~sb3_macd.training.shaping`: training-time reward shaping wrappers
- :mod:`~sb3_macd.training.callbacks`: the SB3 callbacks of a run, one job each
- :mod:`~sb3_macd.training.run`: :func:`train`, stage by stage

A run folder holds::

    config.yaml          the resolved configuration (what produced this run)
    model.zip            the final model
    best_model.zip       the model with the best evaluation success so far (ties: fewer steps)
    checkpoints/         periodic checkpoints ckpt_<timesteps>.zip (and interrupted_<timesteps>.zip on Ctrl-C)
    evaluations.jsonl    one line per evaluation during training
    training.json        the run's record: steps, minutes, machine, final validation evaluation
    tb/                  TensorBoard logs
"""

from sb3_macd.seeds import VALIDATION_SEED
from sb3_macd.training.callbacks import (
    PeriodicCheckpoint,
    StopOnRequest,
    SuccessProgressBar,
    ValidationEvaluation,
    WallClock,
    stage_callbacks,
)
from sb3_macd.training.config import (
    CONFIG_DIR,
    DEFAULTS,
    MERGED,
    METHODS,
    SETTINGS,
    TEAM_SIZE_KEY,
    TrainConfig,
    default_config_path,
    load_config,
    parse_schedule,
)
from sb3_macd.training.models import (
    apply_schedules,
    build_model,
    choose_model,
    evaluate_saved_model,
    load_saved_model,
    load_scenario_config,
    load_vec_normalize,
    model_candidates,
    recorded_choice,
    resume_model,
    rule_checkpoints,
    rule_key,
    saved_scenario,
    warm_start,
)
from sb3_macd.training.run import (
    TrainingInterrupted,
    finish_run,
    prepare_run,
    run_stage,
    train,
    training_env,
    tuned_model,
)
from sb3_macd.training.shaping import CoverageShaping, SuccessBonus

__all__ = [
    "CONFIG_DIR", "CoverageShaping", "DEFAULTS", "MERGED", "METHODS", "PeriodicCheckpoint", "SETTINGS", "StopOnRequest",
    "SuccessBonus", "SuccessProgressBar", "TEAM_SIZE_KEY", "TrainConfig", "TrainingInterrupted", "VALIDATION_SEED",
    "ValidationEvaluation", "WallClock", "apply_schedules", "build_model", "choose_model", "default_config_path",
    "evaluate_saved_model", "finish_run", "load_config", "load_saved_model", "load_scenario_config",
    "load_vec_normalize", "model_candidates", "parse_schedule", "prepare_run", "recorded_choice", "resume_model",
    "rule_checkpoints", "rule_key", "run_stage", "saved_scenario", "stage_callbacks", "train", "training_env", "tuned_model",
    "warm_start",
]  # fmt: skip
