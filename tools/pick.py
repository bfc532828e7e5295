"""Ship a run: pick its model by the checkpoint rule and copy it with its companion files into models/.

    python tools/pick.py runs/ship/navigation_n6_macd_stage3_k60 navigation_n6_macd [--episodes 300]

The rule (the same for every method): among the run's ``best_model.zip``, its last four checkpoints and its
``model.zip``, the one with the highest success on ``--episodes`` validation episodes (seeds 500,000 + k, apart
from training and from the evaluation seeds of the tables), then the fewest steps. Writes ``<name>.zip``,
``<name>.yaml`` (the run's config), ``<name>.train.json``, ``<name>.evaluations.jsonl`` and ``<name>.best.json``
(which candidate, and the others' scores). ``--stages`` takes the ``train.json`` records of earlier stages: the
shipped ``train.json`` then adds up the stages' timesteps (up to the chosen model) and minutes (whole runs).
Without it, a chained sweep cell's ``train.json`` adds up its chain from the earlier cells' own records
(``depends_on``: each up to the model it handed on).
A finished sweep cell (``sweep_cell.json``, ``python train.py --sweep``) already chose by this rule: its choice is
reused when it was made on as many validation episodes and the run has not been trained further since.

A model already shipped under ``<name>`` is replaced only when the new choice is better by the same rule (higher
validation success, then fewer steps) on the same validation episodes (its ``<name>.best.json``'s scores when they
were made on them, else the shipped zip is scored); otherwise nothing is written and the exit status is 1.
``--against ZIP`` sets the model to beat instead (the replaced design's model of this run's task, when the shipped
one was trained on another). The model beaten must have been trained on the run's task (``task_settings``: the
scenario's arguments, slot counts aside); one trained on another task is a one-line error before any work, since
its scores would not be comparable. ``--replace`` ships anyway (say why in models/README.md). ``--archive DIR``
first moves the replaced model's files (``<name>.*``: the zip, its config and records, any earlier stage's
records) to ``DIR``, whose ``README.md`` says what those models were: ``benchmarks/paper/table1.py`` shows each
such folder as labelled earlier rows, and the archived zips still load and evaluate.
"""

from __future__ import annotations

import argparse
import json
import pathlib
import shutil

from sb3_macd.cli import OneLineErrorParser
from sb3_macd.envs import task_settings
from sb3_macd.runs import CHOSEN_MODEL_FILE, RunDir
from sb3_macd.training import (
    VALIDATION_SEED,
    choose_model,
    evaluate_saved_model,
    load_config,
    load_scenario_config,
    recorded_choice,
    rule_key,
)

HERE = pathlib.Path(__file__).resolve().parents[1] / "models"  # where shipped models go


def main() -> None:
    parser = OneLineErrorParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("run", type=pathlib.Path)
    parser.add_argument("name", help="models/<name>.zip")
    parser.add_argument("--episodes", type=int, default=300)
    parser.add_argument("--stages", nargs="*", default=[], help="train.json records of earlier stages to add up")
    parser.add_argument("--replace", action="store_true", help="replace a shipped model even if validation prefers it")
    parser.add_argument(
        "--against",
        type=pathlib.Path,
        help="the model to beat instead of models/<name>.zip: the replaced design's model of this run's task",
    )
    parser.add_argument(
        "--archive",
        type=pathlib.Path,
        help="move the replaced model's files (<name>.*: zip, config, records) to this folder, whose README.md says "
        "what those models were (benchmarks/paper/table1/<chain>/: the tables' labelled earlier rows)",
    )
    args = parser.parse_args()
    if args.archive is not None and not (args.archive / "README.md").is_file():
        parser.error(f"--archive: {args.archive} has no README.md saying what the replaced models were")
    run = RunDir(args.run)
    if not run.training_file.is_file():
        parser.error(f"{args.run} is not a finished run folder (no training.json): pass the folder train.py wrote")
    missing = [p for p in args.stages if not pathlib.Path(p).is_file()]
    if missing:
        parser.error(f"--stages: no such train.json record {missing[0]}")
    rival = args.against or HERE / f"{args.name}.zip"
    if args.against is not None and not args.against.is_file():
        parser.error(f"--against: no such model {args.against}")
    other = _other_task(rival, run) if rival.is_file() else ""
    if other and not args.replace:
        parser.error(f"{rival} was trained on another task ({other}): pass --against a model of this task, or --replace")
    best, scores = choose(run, args.episodes)
    for score in scores:
        print(score)
    verdict = None if other else _against_shipped(rival, best, args.episodes)  # another task's scores say nothing
    if verdict is not None:
        better, against = verdict
        print(against)
        if not better and not args.replace:
            raise SystemExit(f"not shipped: models/{args.name}.zip stays (validation prefers {rival}; --replace overrides)")
    stages = [json.loads(pathlib.Path(p).read_text()) for p in args.stages] if args.stages else chain_stages(run)
    print(ship(run, args.name, best, scores, stages, args.episodes, args.archive, against=verdict and verdict[1]))


def choose(run: RunDir, episodes: int) -> tuple[dict, list[dict]]:
    """The run's model by the checkpoint rule: a finished sweep cell's own choice when it still holds, else chosen
    now on ``episodes`` validation episodes. Returns the chosen candidate's scores and everyone's."""
    trained = run.training()["timesteps"]
    return _sweep_choice(run.path, episodes, trained) or choose_model(run.path, episodes)


def ship(
    run: RunDir,
    name: str,
    best: dict,
    scores: list[dict],
    stages: list[dict],
    episodes: int,
    archive_dir: pathlib.Path | None = None,
    against: str | None = None,
    models: pathlib.Path = HERE,
) -> str:
    """Copy ``run``'s chosen model ``best`` to ``models/<name>.zip`` with its config and records (``stages``: the
    ``train.json`` records of the stages before this run, added up), first moving a replaced model's files to
    ``archive_dir``. ``against`` is the line that says why it replaced the shipped one. Returns what it did."""
    chosen = _chosen_file(run, best)
    if chosen is None:
        raise SystemExit(f"not shipped: the chosen {best['file']} is not in {run.path} (nor its {CHOSEN_MODEL_FILE})")
    if archive_dir is not None and (models / f"{name}.zip").is_file():
        archive(models, name, archive_dir)
    record = run.training()
    shutil.copy(chosen, models / f"{name}.zip")
    shutil.copy(run.config_file, models / f"{name}.yaml")
    shutil.copy(run.evaluations_file, models / f"{name}.evaluations.jsonl")
    train = {
        "timesteps": sum(int(s["timesteps"]) for s in stages) + best["timesteps"] - _start(record),
        "wall_time_min": round(sum(float(s["wall_time_min"]) for s in stages) + record["wall_time_min"], 2),
        "machine": record["machine"],
        "stages": [
            *stages,
            {"run": str(run.path), "timesteps": best["timesteps"] - _start(record), "wall_time_min": record["wall_time_min"]},
        ],  # fmt: skip
    }
    (models / f"{name}.train.json").write_text(json.dumps(train, indent=1))
    note = {"chosen": best, "candidates": scores, "validation_episodes": episodes, "validation_seed": VALIDATION_SEED,
            "rule": "highest validation success, then fewest steps"}  # fmt: skip
    if against:
        note["against"] = against
    (models / f"{name}.best.json").write_text(json.dumps(note, indent=1))
    return f"shipped {chosen} as models/{name}.zip"


def chain_stages(run: RunDir) -> list[dict]:
    """The stages a chained sweep cell started from (``depends_on``, the cells beside it), oldest first: each its
    run, the timesteps up to the model it handed on and its whole wall-clock minutes; [] for any other run."""
    record = run.sweep_cell()
    parent = record and record["cell"].get("depends_on")
    if not parent:
        return []
    earlier = RunDir(run.path.parent / parent)
    done = earlier.sweep_cell()
    if done is None:
        raise SystemExit(f"not shipped: {run.path} started from {earlier.path}, which holds no sweep_cell.json")
    own = {
        "run": str(earlier.path),
        "timesteps": int(done["chosen"]["timesteps"]) - _start(earlier.training()),
        "wall_time_min": float(done["result"]["wall_time_min"]),
    }
    return [*chain_stages(earlier), own]


def archive(models: pathlib.Path, name: str, dest: pathlib.Path) -> list[str]:
    """Move every file of the model ``name`` (``<name>.zip``, ``.yaml``, ``.stage1.yaml``, ``.eval.json``, ...) from
    ``models`` to ``dest``; other models' files stay. Returns the moved names."""
    moved = sorted(path.name for path in models.glob(f"{name}.*"))
    for file_name in moved:
        shutil.move(models / file_name, dest / file_name)
    return moved


def _chosen_file(run: RunDir, best: dict) -> pathlib.Path | None:
    """The file of the chosen candidate; a finished sweep cell's copy of it (``chosen_model.zip``) when the run folder
    no longer holds it (``tools/keep_wip.py`` keeps a finished cell's chosen model, not its checkpoints)."""
    path = run.path / best["file"]
    if path.is_file():
        return path
    record = run.sweep_cell()
    same = record is not None and record.get("chosen", {}).get("file") == best["file"]
    return run.chosen_model_file if same and run.chosen_model_file.is_file() else None


def _sweep_choice(run: pathlib.Path, episodes: int, trained: int) -> tuple[dict, list[dict]] | None:
    """The choice a finished sweep cell made by the same rule on ``episodes`` validation episodes, if any, and
    if the run still ends at the ``trained`` timesteps it was made at."""
    record = RunDir(run).sweep_cell()
    if record is None:
        return None
    if int(record["pick_episodes"]) != episodes or int(record["result"]["timesteps"]) != int(trained):
        return None  # chosen on fewer episodes, or the run was trained further since
    return record["chosen"], record["candidates"]


def _other_task(model: pathlib.Path, run: RunDir) -> str:
    """How the task ``model`` was trained on differs from ``run``'s ("" when it is the same)."""
    trained = load_scenario_config(model) or {}
    config = load_config(run.config_file)
    if trained.get("env", config.env) != config.env:
        return f"{trained['env']}, not {config.env}"
    theirs, ours = task_settings(config.env, trained.get("env_kwargs", {})), task_settings(config.env, config.env_kwargs)
    differ = [k for k in sorted(set(theirs) | set(ours)) if theirs.get(k) != ours.get(k)]
    return ", ".join(f"{k}: {theirs.get(k)}, not {ours.get(k)}" for k in differ)


def _against_shipped(shipped_zip: pathlib.Path, new: dict, episodes: int) -> tuple[bool, str] | None:
    """Whether ``new`` beats the model ``shipped_zip`` (shipped, or ``--against``) by the checkpoint rule on the same
    validation episodes, and the scores as a line; None when there is no such model. The shipped model's score
    is its ``.best.json``'s when that was made on these episodes, else it is measured."""
    if not shipped_zip.is_file():
        return None
    shipped = rival_score(shipped_zip, episodes)
    better = rule_key(new) > rule_key(shipped)
    return better, (
        f"{'better' if better else 'not better'} on {episodes} validation episodes: {new['success']:.1%} / "
        f"{new['steps']:.2f} steps against the shipped {shipped['success']:.1%} / {shipped['steps']:.2f}"
    )


def rival_score(model_zip: pathlib.Path, episodes: int) -> dict:
    """A shipped (or ``--against``) model's validation score: its ``.best.json``'s when made on these episodes,
    else measured on them."""
    score = recorded_choice(model_zip.with_suffix(".best.json"), episodes)
    if score is None:  # scored on other episodes, or never: score it on these
        summary = evaluate_saved_model(model_zip, episodes, VALIDATION_SEED)[0].summary()
        score = {"success": summary["success_mean"] / 100, "steps": summary["steps_mean"]}
    return score


def _start(record: dict) -> int:
    """Timesteps the run started from (a warm start counts its own steps from 0; a resume from its checkpoint)."""
    segments = record.get("segments") or [{"from_timesteps": 0}]
    return int(segments[0]["from_timesteps"])


if __name__ == "__main__":
    main()
