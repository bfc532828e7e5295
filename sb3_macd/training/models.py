"""Models of a run: built from a config, resumed with the config's settings, warm-started, saved, and chosen by
the checkpoint rule on validation episodes."""

from __future__ import annotations

import contextlib
import inspect
import json
import os
import pathlib
import zipfile
from collections.abc import Iterator
from typing import Any

import numpy as np
from stable_baselines3 import PPO
from stable_baselines3.common.utils import FloatSchedule, set_random_seed
from stable_baselines3.common.vec_env import VecNormalize

from sb3_macd.envs.vec import make_vec_env
from sb3_macd.evaluation import run_episodes
from sb3_macd.policies import MACDFeaturesExtractor, MACDPolicy
from sb3_macd.ppo import MACDPPO
from sb3_macd.runs import NORMALIZER, RunDir, read_run_state
from sb3_macd.seeds import VALIDATION_SEED, check_selection_seed
from sb3_macd.serialization import normalizer_from_state, read_data, read_extra
from sb3_macd.training.config import METHODS, TrainConfig, parse_schedule


def load_vec_normalize(path: str | os.PathLike, venv: Any) -> VecNormalize:
    """An SB3 ``VecNormalize`` (reward normalisation only, as in training) over ``venv``, from a model zip saved
    by train.py (the normaliser travels inside it) or a ``.normalizer.json`` file."""
    state = read_extra(path, NORMALIZER) if zipfile.is_zipfile(path) else json.loads(pathlib.Path(path).read_text())
    if state is None:
        raise ValueError(f"{path} carries no reward normaliser")
    env = VecNormalize(
        venv,
        norm_obs=False,
        norm_reward=True,
        gamma=state["gamma"],
        epsilon=state["epsilon"],
        clip_reward=state["clip_reward"],
    )
    env.ret_rms = normalizer_from_state(state, str(path))
    return env


def build_model(config: TrainConfig, env: Any, run_dir: pathlib.Path | None, device: str = "cpu", verbose: int = 0) -> MACDPPO:
    """The config's MACDPPO on ``env``, logging to ``run_dir/tb`` (no TensorBoard without a run folder)."""
    algo_kwargs, policy_kwargs = _config_kwargs(config)
    with _kwargs_errors():
        return _build(config, env, run_dir, device, verbose, algo_kwargs, policy_kwargs)


def _config_kwargs(config: TrainConfig) -> tuple[dict[str, Any], dict[str, Any]]:
    """The config's MACDPPO and policy kwargs (schedules parsed, the method's comm mode), names checked."""
    algo_kwargs = {k: parse_schedule(v) for k, v in config.algo_kwargs.items()}
    policy_kwargs = {"comm": METHODS[config.method], **config.policy_kwargs}
    _check_kwargs(algo_kwargs, policy_kwargs)
    return algo_kwargs, policy_kwargs


@contextlib.contextmanager
def _kwargs_errors() -> Iterator[None]:
    """A bad value in algo_kwargs / policy_kwargs as one ``ValueError`` line."""
    try:
        yield
    except (TypeError, AssertionError, ValueError) as error:
        raise ValueError(f"algo_kwargs / policy_kwargs: {str(error).splitlines()[0] or type(error).__name__}") from None


def resume_model(
    config: TrainConfig, resume: Any, env: Any, run_dir: pathlib.Path, device: str, verbose: int, trusted: bool
) -> MACDPPO:
    """Load ``resume`` to continue with the config's hyperparameters, not the checkpoint's (as rl-zoo3 does).

    PPO's and MACDPPO's settings (``n_epochs``, ``batch_size``, ``cd_kl_weight``, the budget, ...), the schedules
    and the policy kwargs all come from the config, so that a resumed run trains as its ``config.yaml`` says; the
    weights, optimizer state, timestep count and Lagrange multiplier come from the checkpoint. Policy kwargs that
    change the network's shape are refused with a ``ValueError``.
    """
    algo_kwargs, policy_kwargs = _config_kwargs(config)
    with _kwargs_errors():  # the checks a new model makes, without building one
        probe = MACDPPO("MACDPolicy", env, policy_kwargs=policy_kwargs, _init_setup_model=False, **algo_kwargs)
    # Every hyperparameter as a new model from this config would have it (defaults for what the config leaves out);
    # the schedules are set by apply_schedules, the rollout buffer's class is the checkpoint's.
    settings = {name: getattr(probe, name) for name in _hyperparameter_names() if hasattr(probe, name)}
    saved = read_data(resume).get("policy_kwargs")
    saved = dict(saved) if isinstance(saved, dict) else {}
    changed = {**saved, **policy_kwargs}  # what the config leaves out stays as saved
    objects = {"policy_kwargs": changed} if changed != saved else {}
    try:
        model = MACDPPO.load(
            resume,
            env=env,
            device=device,
            trusted=trusted,
            custom_objects=objects,
            tensorboard_log=str(run_dir / "tb"),
            verbose=verbose,
            **settings,
        )
    except RuntimeError as error:  # the saved weights do not fit the network these policy kwargs build
        first = str(error).splitlines()[0]
        raise ValueError(f"{resume}: its weights do not fit the config's policy_kwargs ({first})") from None
    apply_schedules(model, config)
    return model


def reseed_segment(model: MACDPPO, seed: int) -> None:
    """Seed a resumed segment's generators from ``(seed, timesteps)``.

    SB3's ``load`` seeds them with the run's seed, as at the start: the segment would replay the first segment's
    episodes and action noise. A ``SeedSequence`` of the two numbers instead gives every segment its own streams,
    apart from the validation and evaluation episodes (plain integer seeds, :mod:`sb3_macd.seeds`).
    """
    sequence = np.random.SeedSequence([int(seed), int(model.num_timesteps)])
    global_seed, action_seed = (int(v) for v in sequence.generate_state(2))
    set_random_seed(global_seed)  # python, numpy, torch
    model.action_space.seed(action_seed)
    model.get_env().seed(sequence)  # MultiAgentVecEnv: one child sequence per env, used at the next reset


def _algo_kwarg_names() -> set[str]:
    """What a config's ``algo_kwargs`` may hold: MACDPPO's and PPO's arguments."""
    names = set(inspect.signature(MACDPPO.__init__).parameters) | set(inspect.signature(PPO.__init__).parameters)
    return names - {"self", "policy", "env", "kwargs", "policy_kwargs", "seed", "tensorboard_log", "verbose", "device"}


def _hyperparameter_names() -> set[str]:
    """The algo kwargs a resume sets on the loaded model (the schedules are set by ``apply_schedules``)."""
    schedules = {"learning_rate", "clip_range", "clip_range_vf"}
    return _algo_kwarg_names() - schedules - {"rollout_buffer_class", "rollout_buffer_kwargs", "_init_setup_model"}


def _check_kwargs(algo_kwargs: dict[str, Any], policy_kwargs: dict[str, Any]) -> None:
    """Unknown algo_kwargs / policy_kwargs names, with the accepted ones."""
    algo_names = _algo_kwarg_names()
    unknown = sorted(set(algo_kwargs) - algo_names)
    if unknown:
        raise ValueError(f"unknown algo_kwargs {unknown}; accepted: {sorted(algo_names)}")
    policy_names = set(inspect.signature(MACDPolicy.__init__).parameters) | set(
        inspect.signature(MACDFeaturesExtractor.__init__).parameters
    )
    policy_names |= {"ortho_init", "optimizer_class", "optimizer_kwargs", "normalize_images", "log_std_init"}
    policy_names -= {"self", "observation_space", "action_space", "lr_schedule", "kwargs"}
    unknown = sorted(set(policy_kwargs) - policy_names)
    if unknown:
        raise ValueError(f"unknown policy_kwargs {unknown}; accepted: {sorted(policy_names)}")


def _build(config, env, run_dir, device, verbose, algo_kwargs, policy_kwargs) -> MACDPPO:
    return MACDPPO(
        "MACDPolicy",
        env,
        policy_kwargs=policy_kwargs,
        seed=config.seed,
        tensorboard_log=str(run_dir / "tb") if run_dir is not None else None,
        verbose=verbose,
        device=device,
        **algo_kwargs,
    )


def apply_schedules(model: MACDPPO, config: TrainConfig) -> None:
    """Set the learning-rate and clip-range schedules from the config (a safely loaded model has constants)."""
    algo = config.algo_kwargs
    model.learning_rate = parse_schedule(algo.get("learning_rate", 3e-4))
    model._setup_lr_schedule()
    model.clip_range = FloatSchedule(parse_schedule(algo.get("clip_range", 0.2)))
    vf = algo.get("clip_range_vf")
    model.clip_range_vf = None if vf is None else FloatSchedule(parse_schedule(vf))


#: Parameters a warm start may leave at their fresh initialisation: the CDN's map f, whose
#: parametrisation ("monotone" or "mlp") the new run may change, and the KL scale that goes with it.
_WARM_START_OPTIONAL = ("features_extractor.cdn.edge_fn.", "features_extractor.cdn.kl_scale")
#: The critic's parameters: fresh when the run's critic ("team" or "agent") is not the source's, since the value
#: then means another thing (a team's return or an agent's) and may have another input width.
_CRITIC = ("mlp_extractor.critic.", "value_net.", "value_norm.")


def warm_start(model: MACDPPO, source: MACDPPO) -> list[str]:
    """Copy ``source``'s policy weights into ``model``; return the names left at their initialisation.

    Only the CDN's edge map f (and its KL scale) may differ, so that a model trained with one f warm-starts a run
    with another, and the critic, which starts fresh when the run's critic mode differs from the source's; any
    other difference is a one-line ``ValueError``.
    """
    state = source.policy.state_dict()
    if _critic_mode(model) != _critic_mode(source):
        state = {k: v for k, v in state.items() if not k.startswith(_CRITIC)}
    own = model.policy.state_dict()
    shapes = [k for k, v in state.items() if k in own and own[k].shape != v.shape]
    if shapes:
        raise ValueError(f"the warm-start model's network does not match this run's (shapes differ in {shapes[:4]})")
    result = model.policy.load_state_dict(state, strict=False)
    names = list(result.missing_keys) + list(result.unexpected_keys)
    # SB3 also lists the shared extractor under pi_/vf_features_extractor: the same tensors.
    allowed = _WARM_START_OPTIONAL + (_CRITIC if _critic_mode(model) != _critic_mode(source) else ())
    wrong = [name for name in names if not name.removeprefix("pi_").removeprefix("vf_").startswith(allowed)]
    if wrong:
        raise ValueError(f"the warm-start model's network does not match this run's (differs in {wrong[:4]})")
    fresh = [name for name in result.missing_keys if name.startswith(("features_extractor.", *_CRITIC))]
    if fresh:
        print(f"warm start: {', '.join(fresh)} start fresh (not in the source model, or its critic is another kind)")
    return fresh


def _critic_mode(model: MACDPPO) -> str:
    return (model.policy_kwargs or {}).get("critic", "team")


def load_scenario_config(path: str | os.PathLike) -> dict[str, Any] | None:
    """The scenario a saved model was trained on (``{"env", "env_kwargs", "method", "stage"}``), if recorded."""
    scenario = read_data(path).get("scenario_config")  # plain JSON: nothing is unpickled
    return scenario if isinstance(scenario, dict) else None


#: how many of a run's newest periodic checkpoints the checkpoint rule chooses among
RULE_CHECKPOINTS = 4


def rule_checkpoints(run_dir: pathlib.Path) -> list[pathlib.Path]:
    """The periodic checkpoints the checkpoint rule chooses among: the last ``RULE_CHECKPOINTS``, oldest first."""
    return sorted(RunDir(run_dir).checkpoints(), key=lambda p: read_run_state(p)["timesteps"])[-RULE_CHECKPOINTS:]


def model_candidates(run_dir: pathlib.Path) -> list[pathlib.Path]:
    """What the checkpoint rule chooses among: ``best_model.zip``, the last four checkpoints, ``model.zip``."""
    run = RunDir(run_dir)
    found = [run.best_model_file, *rule_checkpoints(run.path), run.model_file]
    return [p for p in found if p.is_file()]


def saved_scenario(path: str | os.PathLike, env: str | None = None) -> tuple[str, dict[str, Any]]:
    """The scenario a model zip was trained on, as its name and arguments; ``env`` names it for a model that does
    not record it, and must agree with one that does. Bad input is a one-line ``ValueError``/``FileNotFoundError``."""
    if not pathlib.Path(path).is_file():
        raise FileNotFoundError(f"no such model file: {path}")
    try:
        trained = load_scenario_config(path) or {}
    except Exception as error:  # a file that is not an SB3 zip
        raise ValueError(f"{path} is not an SB3 model zip ({error})") from None
    if env and trained.get("env") and env != trained["env"]:
        raise ValueError(f"{path} was trained on {trained['env']}, not {env}")
    name = trained.get("env") or env
    if name is None:
        raise ValueError(f"{path} does not record its scenario: pass --env")
    return name, dict(trained.get("env_kwargs", {}))


def load_saved_model(
    path: str | os.PathLike, env: str | None = None, trusted: bool = False, **env_overrides: Any
) -> tuple[MACDPPO, str, dict[str, Any]]:
    """A model zip on the scenario it was trained on (:func:`saved_scenario`; ``env_overrides`` change its
    arguments, e.g. the team size): the model, the scenario's name and its arguments. ``trusted``: SB3's
    unpickling (files you trust only)."""
    name, env_kwargs = saved_scenario(path, env)
    env_kwargs.update(env_overrides)
    model = MACDPPO.load(path, env=make_vec_env(name, 1, **env_kwargs), device="cpu", trusted=trusted)
    return model, name, env_kwargs


def evaluate_saved_model(
    path: str | os.PathLike, episodes: int, seed: int, name: str = "model", **env_overrides: Any
) -> tuple[Any, MACDPPO]:
    """Load a model zip (:func:`load_saved_model`) and run ``episodes`` episodes on seeds ``seed + k``; return
    the ``EpisodeResults`` and the model."""
    model, env, env_kwargs = load_saved_model(path, **env_overrides)
    return run_episodes(model, env, env_kwargs, episodes, seed=seed, name=name), model


def rule_key(score: dict[str, Any]) -> tuple[float, float]:
    """The checkpoint rule's order of two scores (``success`` as a fraction, ``steps``): higher success, then
    fewer steps; the larger key is the better model."""
    return float(score["success"]), -float(score["steps"])


def recorded_choice(best_file: str | os.PathLike, episodes: int, seed: int = VALIDATION_SEED) -> dict[str, Any] | None:
    """The chosen model's scores that a shipped model's ``<name>.best.json`` holds (written by ``tools/pick.py``, or
    a sweep cell's ``sweep_cell.json`` copied there, whose ``pick_episodes`` the sweep ran on ``VALIDATION_SEED``),
    when they were made on these validation episodes; None when there is no record or it was made on others."""
    best_file = pathlib.Path(best_file)
    if not best_file.is_file():
        return None
    record = json.loads(best_file.read_text())
    if "pick_episodes" in record:  # a sweep cell's record: chosen by the sweep on the validation seeds
        record = {**record, "validation_episodes": record["pick_episodes"], "validation_seed": VALIDATION_SEED}
    same = record.get("validation_episodes") == episodes and record.get("validation_seed") == seed
    return record["chosen"] if same else None


def choose_model(
    run_dir: str | os.PathLike, episodes: int = 300, seed: int = VALIDATION_SEED
) -> tuple[dict[str, Any], list[dict[str, Any]]]:
    """The checkpoint rule, the same for every method: among :func:`model_candidates`, the highest success on
    ``episodes`` validation episodes (seeds ``VALIDATION_SEED + k``, apart from training and from the tables'
    evaluation seeds), then the fewest steps. Returns the chosen candidate's scores and everyone's."""
    check_selection_seed(seed, episodes)
    run_dir = pathlib.Path(run_dir)
    scores = []
    for path in model_candidates(run_dir):
        result, model = evaluate_saved_model(path, episodes, seed)
        s = result.summary()
        scores.append(
            {
                "file": str(path.relative_to(run_dir)),
                "timesteps": int(model.num_timesteps),
                "success": s["success_mean"] / 100,
                "steps": round(s["steps_mean"], 3),
                "kept_fraction": round(s["kept_fraction"], 3),
            }
        )
    if not scores:
        raise ValueError(f"{run_dir} holds no model to choose from")
    return max(scores, key=rule_key), scores
