"""train.py --sweep / --tune and evaluate.py --sweep: specs, dependencies, resume after a kill, the tables."""

import hashlib
import json
import os
import pathlib
import shutil
import signal
import subprocess
import sys
import time
import types

import numpy as np
import pytest
import yaml
from conftest import TINY_RUN

from sb3_macd import runs, sweeps
from sb3_macd.cli import evaluate_main, train_main
from sb3_macd.training import VALIDATION_SEED, TrainConfig, load_config, train

ROOT = pathlib.Path(__file__).resolve().parents[1]
SMOKE = ROOT / "sb3_macd" / "sweeps" / "smoke.yaml"
TINY_CELL = {k: v for k, v in TINY_RUN.items() if k not in ("env", "method", "total_timesteps", "torch_threads")}


def load_script(relative_path):
    """A script of the repository (``tools/pick.py``, ``studies/prey_choice.py``) imported as a module."""
    import importlib.util

    spec = importlib.util.spec_from_file_location(pathlib.Path(relative_path).stem, ROOT / relative_path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def write_spec(folder, **spec):
    path = folder / "spec.yaml"
    path.write_text(yaml.safe_dump(spec))
    return path


@pytest.mark.parametrize(
    "spec, message",
    [
        ({"cells": [{"name": "a", "colour": 1}]}, "unknown key 'colour'"),
        ({"cells": [{"name": "a"}], "sedes": [0]}, "unknown key 'sedes'"),
        ({"cells": [{"name": "a", "env": "tag"}]}, "unknown scenario 'tag'"),
        ({"cells": [{"name": "a", "init_from": "b"}, {"name": "b", "init_from": "a"}]}, "cycle: a -> b -> a"),
        ({"cells": [{"name": "a", "init_from": "nowhere"}]}, "init_from 'nowhere' names no cell"),
        ({"cells": [{"name": "a", "team": "3v1"}]}, "team '3v1' is not a team size"),
        ({"cells": [{"name": "a", "team": [3, 4]}]}, "needs {team} in its name"),
        ({"cells": [{"name": "a"}], "methods": ["magic"]}, "unknown method 'magic'"),
    ],
)
def test_a_bad_spec_is_a_one_line_error_before_anything_starts(tmp_path, capsys, spec, message):
    path = write_spec(tmp_path, name="bad", **spec)
    out = tmp_path / "sweep"
    with pytest.raises(SystemExit) as exit_info:
        train_main(["--sweep", str(path), "--out", str(out)])
    err = capsys.readouterr().err.strip()
    assert exit_info.value.code == 2
    assert message in err and len(err.splitlines()) == 1, err
    assert not out.exists()


SPECS = [*(ROOT / "sb3_macd" / "sweeps").glob("*.yaml"), *(ROOT / "studies" / "sweeps").glob("*.yaml")]


@pytest.mark.parametrize("spec", sorted(str(p.relative_to(ROOT)) for p in SPECS))
def test_every_shipped_spec_loads(spec, tmp_path):
    path = ROOT / spec
    if "space" in yaml.safe_load(path.read_text()):
        sweeps.load_search(path)
    else:
        _, cells = sweeps.load_sweep(path, root=tmp_path)
        assert cells and all(c.config.total_timesteps > 0 for c in cells)


def test_single_run_flags_do_not_combine_with_a_sweep(capsys):
    with pytest.raises(SystemExit):
        train_main(["--sweep", str(SMOKE), "--timesteps", "100"])
    assert "--timesteps does not apply with --sweep" in capsys.readouterr().err


def test_the_spec_expands_to_cells_in_dependency_order(tmp_path):
    spec, cells = sweeps.load_sweep(SMOKE, tmp_path)
    ids = [c.id for c in cells]
    assert len(cells) == 3 * 2 * 2 and len(set(ids)) == len(ids)
    for cell in cells:
        assert cell.run_dir == tmp_path / cell.id
        if cell.depends_on:
            assert ids.index(cell.depends_on) < ids.index(cell.id)
    first = [(c.method, c.seed) for c in cells if c.name == cells[0].name][: len(spec["methods"])]
    assert first == [(m, 0) for m in spec["methods"]]  # every method's seed 0 before any seed 1: a cut is fair
    nav4 = next(c for c in cells if c.id == "nav4_transfer_s1")
    assert nav4.depends_on == "nav3_transfer_s1" and nav4.config.env_kwargs["n_agents"] == 4
    assert nav4.config.method == "transfer" and nav4.config.seed == 1 and nav4.table


def test_a_stage_of_a_chain_is_not_a_table_row(tmp_path):
    cells = [
        {"name": "stage1", "team": 3},
        {"name": "stage2", "team": 3, "init_from": "stage1"},
        {"name": "n4", "team": 4, "init_from": "stage2"},
    ]
    _, expanded = sweeps.load_sweep(write_spec(tmp_path, name="chain", methods=["macd"], cells=cells), tmp_path)
    assert {c.name: c.table for c in expanded} == {"stage1": False, "stage2": True, "n4": True}


def tiny_cell(tmp_path, timesteps):
    spec = write_spec(tmp_path, name="one", methods=["macd"], cells=[{"name": "a", **TINY_CELL, "timesteps": timesteps}])
    return sweeps.load_sweep(spec, tmp_path / "sweep")[1][0]


def test_an_unfinished_cell_continues_from_its_checkpoint_and_a_finished_one_is_not_retrained(tmp_path):
    cell = tiny_cell(tmp_path, 256)
    assert sweeps.cell_status(cell)["state"] == "not started"
    half = cell.config.override({"total_timesteps": 128})
    train(half, cell.run_dir, progress=False)  # as if the sweep was killed at 128 steps
    status = sweeps.cell_status(cell)
    assert (status["state"], status["timesteps"]) == ("in progress", 128)
    reports = []
    sweeps.run_cell(cell, pick_episodes=2, report=reports.append)
    status = sweeps.cell_status(cell)
    assert (status["state"], status["timesteps"]) == ("done", 256) and "on 2 validation episodes" in status["detail"]
    segments = json.loads((cell.run_dir / "training.json").read_text())["segments"]
    assert [s["from_timesteps"] for s in segments] == [0, 128]  # continued, not from zero
    assert reports[-1]["done"] and reports[-1]["timesteps"] == 256
    lines = [json.loads(x)["timesteps"] for x in (cell.run_dir / "evaluations.jsonl").read_text().splitlines()]
    assert lines == sorted(set(lines))  # no evaluation twice
    done = (cell.run_dir / sweeps.DONE_FILE).read_text()
    sweeps.run_cell(cell, pick_episodes=2)
    assert (cell.run_dir / sweeps.DONE_FILE).read_text() == done
    assert len(json.loads((cell.run_dir / "training.json").read_text())["segments"]) == 2


def test_a_setting_added_to_the_package_at_its_default_leaves_finished_cells_finished(tmp_path):
    """A finished cell's record predates a setting the package added since (its config does not name it): at
    its default the cell is not retrained; set to anything else, or a recorded setting changed, it is."""
    cell = tiny_cell(tmp_path, 256)
    cell.run_dir.mkdir(parents=True)
    recorded = json.loads(json.dumps(sweeps.trial.comparable(cell.config)))
    del recorded["uncovered_penalty"]  # as the records written before that setting existed
    (cell.run_dir / sweeps.DONE_FILE).write_text(json.dumps({"config": recorded}))
    assert sweeps.finished_record(cell) is not None
    cell.config = cell.config.override({"uncovered_penalty": 0.5})
    assert sweeps.finished_record(cell) is None
    status = sweeps.cell_status(cell)  # what --status says before a driver would retrain it
    assert status["state"] == "changed" and "(uncovered_penalty)" in status["detail"], status
    cell.config = cell.config.override({"uncovered_penalty": 0.0, "success_bonus": 1.0})
    assert sweeps.finished_record(cell) is None


def test_an_algo_setting_named_at_its_default_leaves_finished_cells_finished(tmp_path):
    """A spec that names an algo setting its record did not (``separate_gate_clip: false``, MACDPPO's default),
    or a record that named one the spec now leaves to its default, is the same run; another value is not."""
    cell = tiny_cell(tmp_path, 256)
    cell.run_dir.mkdir(parents=True)
    recorded = json.loads(json.dumps(sweeps.trial.comparable(cell.config)))
    (cell.run_dir / sweeps.DONE_FILE).write_text(json.dumps({"config": recorded}))
    original, algo = cell.config, cell.config.algo_kwargs
    cell.config = cell.config.override({"algo_kwargs": {**algo, "separate_gate_clip": False, "target_kl": None}})
    assert sweeps.finished_record(cell) is not None
    cell.config = cell.config.override({"algo_kwargs": {**algo, "separate_gate_clip": True}})
    assert sweeps.finished_record(cell) is None
    assert "(algo_kwargs)" in sweeps.cell_status(cell)["detail"]
    recorded["algo_kwargs"] = {**recorded["algo_kwargs"], "store_cognition_noise": False}
    (cell.run_dir / sweeps.DONE_FILE).write_text(json.dumps({"config": recorded}))
    cell.config = original  # names neither
    assert sweeps.finished_record(cell) is not None


def test_status_shows_a_failed_cell_and_a_cell_waiting_for_its_start(tmp_path, capsys):
    cells = [{"name": "a", **TINY_CELL, "timesteps": 64}, {"name": "b", **TINY_CELL, "timesteps": 64, "init_from": "a"}]
    spec = write_spec(tmp_path, name="two", methods=["macd"], cells=cells)
    first, second = sweeps.load_sweep(spec, tmp_path / "sweep")[1]
    first.run_dir.mkdir(parents=True)
    (first.run_dir / sweeps.FAILED_FILE).write_text(json.dumps({"error": "ValueError: boom"}))
    rows = sweeps.sweep_status([first, second])
    assert [(r["state"], r["detail"]) for r in rows] == [("failed", "ValueError: boom"), ("waiting", "for a_macd_s0")]
    assert train_main(["--sweep", str(spec), "--out", str(tmp_path / "sweep"), "--status"]) == 0
    out = capsys.readouterr().out.splitlines()
    assert out[0].endswith("0 of 2 cells done") and "failed" in out[2] and "waiting" in out[3]


def test_a_dependant_of_a_failed_cell_fails_with_the_reason(tmp_path):
    (tmp_path / "a").mkdir()
    (tmp_path / "a" / sweeps.FAILED_FILE).write_text(json.dumps({"error": "ValueError: boom"}))
    with pytest.raises(RuntimeError, match="a, failed: ValueError: boom"):
        sweeps.trial.wait_for(tmp_path / "a", poll=0.01)


def test_a_second_process_cannot_train_into_a_folder_in_use(tmp_path):
    config = TrainConfig.from_dict(TINY_RUN)
    held = runs.lock_run_dir(tmp_path / "run")
    try:
        with pytest.raises(ValueError, match="another process is training in"):
            train(config, tmp_path / "run", progress=False)
    finally:
        held.close()


def test_a_second_driver_on_a_sweep_folder_is_refused_in_one_line(tmp_path, capsys):
    out = tmp_path / "smoke"
    held = runs.lock_run_dir(out)  # the first driver
    try:
        with pytest.raises(SystemExit) as stop:
            train_main(["--sweep", str(SMOKE), "--out", str(out)])
    finally:
        held.close()
    err = capsys.readouterr().err.strip()
    assert stop.value.code == 2 and len(err.splitlines()) == 1 and "another process is training in" in err
    assert not (out / "cells.json").exists()  # refused before it wrote anything


def test_a_damaged_newest_checkpoint_is_passed_over_with_a_warning(tmp_path):
    cell = tiny_cell(tmp_path, 256)
    train(cell.config.override({"total_timesteps": 256, "checkpoint_freq": 64}), cell.run_dir, progress=False)
    (cell.run_dir / "model.zip").unlink()  # as if killed before the end
    checkpoints = sorted(cell.run_dir.glob("checkpoints/ckpt_*.zip"), key=lambda p: int(p.stem.split("_")[1]))
    newest, before = checkpoints[-1], checkpoints[-2]
    newest.write_bytes(newest.read_bytes()[:100])  # a kill or a full disk cut its write short
    with pytest.warns(UserWarning, match="passing over a damaged checkpoint"):
        assert sweeps.newest_checkpoint(cell.run_dir) == before


def test_a_full_disk_during_a_checkpoint_write_loses_nothing_before_it(tmp_path, monkeypatch):
    import errno

    cell = tiny_cell(tmp_path, 256)
    config = cell.config.override({"total_timesteps": 256, "checkpoint_freq": 64})
    real_fsync, calls = runs.os.fsync, []

    def full_disk(fd):  # the third checkpoint's write: half of it reaches the disk, then ENOSPC
        name = os.readlink(f"/proc/self/fd/{fd}")
        if "ckpt_" in name and name.endswith(".zip.tmp"):
            calls.append(name)
            if len(calls) == 3:
                os.ftruncate(fd, os.fstat(fd).st_size // 2)
                raise OSError(errno.ENOSPC, "No space left on device")
        real_fsync(fd)

    monkeypatch.setattr(runs.os, "fsync", full_disk)
    with pytest.raises(OSError, match="No space left"):
        train(config, cell.run_dir, progress=False)
    monkeypatch.setattr(runs.os, "fsync", real_fsync)
    assert list(cell.run_dir.rglob("*.tmp"))  # the cut write is a temporary file, never a checkpoint
    newest = sweeps.newest_checkpoint(cell.run_dir)
    assert runs.read_run_state(newest)["timesteps"] == 128  # the two complete checkpoints are intact
    sweeps.run_cell(cell, pick_episodes=2)  # the sweep's resume continues from there
    assert sweeps.cell_status(cell)["state"] == "done" and not list(cell.run_dir.rglob("*.tmp"))


def _holder_of(lock: pathlib.Path) -> int | None:
    """The pid of the process that has ``lock`` open (the trial training into that run folder), if any."""
    for fd_dir in pathlib.Path("/proc").glob("[0-9]*/fd"):
        try:
            if any(os.readlink(fd) == str(lock) for fd in fd_dir.iterdir()):
                return int(fd_dir.parent.name)
        except OSError:
            continue
    return None


@pytest.mark.slow
def test_a_trial_worker_killed_mid_cell_loses_at_most_a_checkpoint_interval_and_no_other_cell(tmp_path):
    cells = [{"name": "a", **TINY_CELL, "timesteps": 4096}, {"name": "b", **TINY_CELL, "timesteps": 256}]
    spec = write_spec(tmp_path, name="two", methods=["macd"], pick_episodes=2, cells=cells)
    out = tmp_path / "sweep"
    command = [sys.executable, str(ROOT / "train.py"), "--sweep", str(spec), "--workers", "1", "--out", str(out)]
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    driver = subprocess.Popen(command, cwd=tmp_path, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    run_a = out / "a_macd_s0"
    deadline = time.time() + 300
    while not list(run_a.glob("checkpoints/ckpt_*.zip")) and time.time() < deadline:
        time.sleep(0.1)
    worker = _holder_of((run_a / ".lock").resolve())
    assert worker is not None and worker != driver.pid
    os.kill(worker, signal.SIGKILL)  # kill -9 of the trial's worker, wherever it is in its step
    first, _ = driver.communicate(timeout=600)
    assert driver.returncode == 1 and "a_macd_s0" in first, first[-2000:]
    kept = max(runs.read_run_state(p)["timesteps"] for p in run_a.glob("checkpoints/ckpt_*.zip"))
    b_record = (out / "b_macd_s0" / sweeps.DONE_FILE).read_text()  # the other cell ran and finished meanwhile
    again = subprocess.run(command, cwd=tmp_path, env=env, capture_output=True, text=True, timeout=600)
    assert "2 of 2 cells done" in again.stdout, again.stdout[-2000:] + again.stderr[-2000:]
    segments = json.loads((run_a / "training.json").read_text())["segments"]
    assert segments[-1]["from_timesteps"] == kept and segments[-1]["to_timesteps"] >= 4096
    lines = [json.loads(x)["timesteps"] for x in (run_a / "evaluations.jsonl").read_text().splitlines()]
    assert lines == sorted(set(lines))
    assert (out / "b_macd_s0" / sweeps.DONE_FILE).read_text() == b_record  # not touched by the resume


def _sweep_command(out):
    return [sys.executable, str(ROOT / "train.py"), "--sweep", str(SMOKE), "--workers", "2", "--out", str(out)]


def test_the_smoke_sweep_survives_a_killed_driver_and_prints_both_tables(tmp_path, capsys, monkeypatch):
    out = tmp_path / "smoke"
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    driver = subprocess.Popen(_sweep_command(out), cwd=tmp_path, env=env, start_new_session=True,
                              stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)  # fmt: skip
    deadline = time.time() + 600
    try:
        while time.time() < deadline and not list(out.glob(f"*/{sweeps.DONE_FILE}")):
            assert driver.poll() is None, "the sweep driver exited before any cell finished"
            time.sleep(0.2)
    finally:
        os.killpg(driver.pid, signal.SIGKILL)  # kill -9 of the driver and everything it started
        driver.wait()
    finished = {p.parent.name: p.read_text() for p in out.glob(f"*/{sweeps.DONE_FILE}")}
    assert finished, "no cell finished within 10 minutes"
    assert len(finished) < 12
    time.sleep(1)

    again = subprocess.run(_sweep_command(out), cwd=tmp_path, env=env, capture_output=True, text=True, timeout=900)
    assert again.returncode == 0, again.stdout[-3000:] + again.stderr[-3000:]
    assert "12 of 12 cells done" in again.stdout
    assert not sweeps.driver.ray_temp_dir(out).exists()  # Ray's session files of the sweep are gone
    for name, record in finished.items():  # not retrained
        assert (out / name / sweeps.DONE_FILE).read_text() == record
        assert len(json.loads((out / name / "training.json").read_text())["segments"]) == 1
    for run_dir in (p.parent for p in out.glob(f"*/{sweeps.DONE_FILE}")):
        lines = [json.loads(x)["timesteps"] for x in (run_dir / "evaluations.jsonl").read_text().splitlines()]
        assert lines == sorted(set(lines)), run_dir
        assert json.loads((run_dir / "training.json").read_text())["segments"][-1]["to_timesteps"] == 2048
    nav4 = json.loads((out / "nav4_macd_s0" / sweeps.DONE_FILE).read_text())
    assert nav4["init_from"] == str((out / "nav3_macd_s0" / sweeps.CHOSEN).resolve())

    plot = tmp_path / "curves.png"
    assert evaluate_main(["--sweep", str(out), "--episodes", "4", "--plot", str(plot)]) == 0
    text = capsys.readouterr().out
    assert "Table I: cooperative navigation" in text and "Table II: predator-prey" in text
    assert "| 3 |" in text and "| 4 |" in text and "| 2v1 |" in text and "Several seeds" in text
    assert plot.stat().st_size > 10_000
    assert evaluate_main(["--sweep", str(out), "--episodes", "4", "--format", "json"]) == 0
    tables = json.loads(capsys.readouterr().out)
    row = tables["navigation"][0]
    assert row["team"] == "3" and row["macd seeds"] == 2 and row["transfer seeds"] == 2
    assert 0 <= row["macd success"] <= 100 and row["macd messages"] >= 0 and len(row["macd vs transfer"].split()) == 3

    # The evaluation cache follows a run folder copied elsewhere (new mtimes), as models/wip keeps it, and is
    # keyed by the model's content: the copy is not evaluated again, a changed model is.
    copy = tmp_path / "copied" / "nav3_macd_s0"
    shutil.copytree(out / "nav3_macd_s0", copy, copy_function=shutil.copyfile)
    cell = {"id": "nav3_macd_s0", "run_dir": str(copy)}
    cached = sweeps.tables.cached_evaluation(copy)
    assert cached["key"]["episodes"] == 4 and len(cached["episodes"]["steps"]) == 4

    def must_not_run(*args, **kwargs):
        raise AssertionError("evaluated again although the cache holds this model's episodes")

    monkeypatch.setattr(sweeps.tables, "evaluate_saved_model", must_not_run)
    again = sweeps.evaluate_cell(cell, 4, sweeps.tables.EVAL_SEED)
    assert again.steps.tolist() == cached["episodes"]["steps"]
    (copy / sweeps.CHOSEN).write_bytes((copy / sweeps.CHOSEN).read_bytes() + b"\0")
    with pytest.raises(AssertionError, match="evaluated again"):
        sweeps.evaluate_cell(cell, 4, sweeps.tables.EVAL_SEED)


def test_the_tables_mark_every_communicating_method_against_no_communication_when_it_ran():
    from sb3_macd.evaluation import EpisodeResults

    rng = np.random.default_rng(0)

    def results(steps_mean):
        steps = rng.normal(steps_mean, 2.0, size=200)
        return EpisodeResults("m", np.ones(200), steps, -steps / 100, np.ones(200), np.ones(200))

    entries = [
        {"env": "predator_prey", "team": "3v1", "method": m, "seed": 0, "result": results(mean)}
        for m, mean in (("macd", 15.0), ("transfer", 15.0), ("none", 20.0))
    ]
    payload, text = sweeps.paper_tables(entries)
    row = payload["predator_prey"][0]
    assert row["macd vs transfer"] == "= = =" and row["none vs transfer"] == "= - -"
    assert row["macd vs none"] == "= + +" and row["transfer vs none"] == "= + +" and "none vs none" not in row
    assert "| MACD-RL vs no communication | TRANSFER vs no communication |" in text
    without = sweeps.paper_tables([e for e in entries if e["method"] != "none"])[0]["predator_prey"][0]
    assert not any(k.endswith("vs none") for k in without)


def test_the_tables_take_more_columns_per_team_in_every_format():
    from sb3_macd.evaluation import EpisodeResults

    steps = np.arange(10.0, 20.0)
    result = EpisodeResults("m", np.ones(10), steps, -steps / 100, np.ones(10), np.ones(10))
    entries = [{"env": "predator_prey", "team": t, "method": "macd", "seed": 0, "result": result} for t in ("5v2", "3v1")]
    columns = {"paper steps": {"3v1": "20.2"}, "minutes": {"3v1": "12", "5v2": "30"}}
    payload, text = sweeps.paper_tables(entries, titles=False, columns=columns)
    lines = text.splitlines()
    assert lines[0].endswith("| paper steps | minutes |") and lines[1].count("---|") == lines[0].count(" | ") + 1
    assert lines[2].startswith("| 3v1 |") and lines[2].endswith("| 20.2 | 12 |")
    assert lines[3].startswith("| 5v2 |") and lines[3].endswith("| - | 30 |")  # a team the column does not give
    assert payload["predator_prey"][1]["minutes"] == "30"
    csv_text = sweeps.paper_tables(entries, "csv", columns=columns)[1]
    assert csv_text.splitlines()[1].endswith(",paper steps,minutes") and csv_text.splitlines()[2].endswith(",20.2,12")


def test_table2_tables_the_current_design_from_its_records(tmp_path, monkeypatch):
    sys.path.insert(0, str(ROOT / "benchmarks" / "paper"))
    import table2

    spec = tmp_path / "spec.yaml"
    spec.write_text(yaml.safe_dump({"name": "t2", "methods": ["macd", "transfer"], "seeds": [0, 1]}))
    records = tmp_path / "records"
    rng = np.random.default_rng(0)

    def cell(team, method, seed, minutes, parent=None):
        folder = records / f"pp{team}_{method}_s{seed}"
        folder.mkdir(parents=True)
        record = {"env": "predator_prey", "team": team, "method": method, "seed": seed, "id": folder.name,
                  "depends_on": parent}  # fmt: skip
        (folder / sweeps.DONE_FILE).write_text(json.dumps({"cell": record, "result": {"wall_time_min": minutes}}))
        steps = rng.normal(15.0, 1.0, size=20).tolist()
        episodes = {"success": [True] * 20, "steps": steps, "reward": [-s / 10 for s in steps],
                    "messages": [1.0] * 20, "candidates": [2.0] * 20}  # fmt: skip
        key = {"episodes": 20, "seed": 1_000_000, "model_sha256": hashlib.sha256(folder.name.encode()).hexdigest()}
        (folder / "sweep_eval.json").write_text(json.dumps({"key": key, "episodes": episodes}))

    assert "No team has ended" in table2.current_lines(records, spec)[0]
    for method in ("macd", "transfer"):
        for seed in (0, 1):
            cell("3v1", method, seed, 10.0 + seed + (method == "transfer"))
            cell("5v2", method, seed, 20.0, parent=f"pp3v1_{method}_s{seed}")
    models = tmp_path / "models"
    models.mkdir()
    for team in ("3v1", "5v2"):  # seed 0's chosen models are shipped at 3v1; at 5v2 a TRANSFER zip differs
        (models / f"predator_prey_{team}_macd.zip").write_bytes(f"pp{team}_macd_s0".encode())
        (models / f"predator_prey_{team}_transfer.zip").write_bytes(b"pp3v1_transfer_s0" if team == "3v1" else b"x")
    monkeypatch.setattr(table2, "shipped_model", lambda team, method: models / f"predator_prey_{team}_{method}.zip")
    how, text = table2.current_lines(records, spec)
    assert "Several seeds" in how and "20 episodes per model" in how
    lines = text.splitlines()
    assert lines[0].endswith("| minutes MACD-RL / TRANSFER (chain, mean over seeds) | shipped: seed 0's models |")
    # 3v1: MACD-RL 10 and 11 minutes, TRANSFER 11 and 12; 5v2 adds 20 to each chain
    assert lines[2].startswith("| 3v1 |") and lines[2].endswith("| 20.2 | 22.17 | 10 / 12 | yes |")
    assert lines[3].startswith("| 5v2 |") and lines[3].endswith("| 31.12 | 34.25 | 30 / 32 | no |")


def test_a_tiny_search_writes_a_config_train_py_reads(tmp_path):
    space = {
        "name": "tiny",
        "cell": {"method": "macd", **TINY_CELL, "timesteps": 256},
        "space": {"algo_kwargs.learning_rate": {"loguniform": [1.0e-4, 1.0e-3]}, "algo_kwargs.n_epochs": {"choice": [1, 2]}},
        "asha": {"grace_period": 64, "reduction_factor": 2},
    }
    path = tmp_path / "space.yaml"
    path.write_text(yaml.safe_dump(space))
    command = [sys.executable, str(ROOT / "train.py"), "--tune", str(path), "--trials", "2", "--workers", "2",
               "--out", str(tmp_path / "tune")]  # fmt: skip
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    done = subprocess.run(command, cwd=tmp_path, env=env, capture_output=True, text=True, timeout=900)
    assert done.returncode == 0, done.stdout[-3000:] + done.stderr[-3000:]
    best = tmp_path / "tune" / "best_config.yaml"
    config = load_config(best)
    assert config.algo_kwargs["n_epochs"] in (1, 2) and 1e-4 <= config.algo_kwargs["learning_rate"] <= 1e-3
    assert config.env_kwargs["n_agents"] == 3 and config.total_timesteps == 256
    assert len(json.loads((tmp_path / "tune" / "trials.json").read_text())) == 2


def test_a_bad_search_space_is_a_one_line_error(tmp_path, capsys):
    path = tmp_path / "space.yaml"
    path.write_text(yaml.safe_dump({"cell": {"team": 3}, "space": {"algo_kwargs.lr": {"normal": [0, 1]}}}))
    with pytest.raises(SystemExit):
        train_main(["--tune", str(path)])
    err = capsys.readouterr().err.strip()
    assert "space algo_kwargs.lr: expected one of" in err and len(err.splitlines()) == 1


def test_a_sweep_joins_a_running_cluster_with_address(tmp_path):
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    import secrets

    ray = pathlib.Path(sys.executable).with_name("ray")
    start = [str(ray), "start", "--head", f"--port={port}", "--num-cpus=1", "--include-dashboard=false", "--block"]
    # Ray 2.61's token authentication: the head and every driver share the token (here by RAY_AUTH_TOKEN)
    env = {**os.environ, "PYTHONPATH": str(ROOT), "RAY_AUTH_TOKEN": secrets.token_hex(16)}
    head = subprocess.Popen(start, env=env, start_new_session=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        spec = write_spec(
            tmp_path, name="one", methods=["macd"], pick_episodes=2, cells=[{"name": "a", **TINY_CELL, "timesteps": 128}]
        )
        command = [sys.executable, str(ROOT / "train.py"), "--sweep", str(spec), "--address", f"127.0.0.1:{port}",
                   "--out", str(tmp_path / "sweep")]  # fmt: skip
        (tmp_path / "home").mkdir()
        stranger = {k: v for k, v in env.items() if k != "RAY_AUTH_TOKEN"} | {"HOME": str(tmp_path / "home")}
        for _ in range(60):  # the head needs a few seconds to accept drivers; one without the token is refused
            refused = subprocess.run(command, cwd=tmp_path, env=stranger, capture_output=True, text=True, timeout=600)
            if "Token authentication" in refused.stderr:
                break
            time.sleep(2)
        assert refused.returncode == 2 and len(refused.stderr.strip().splitlines()) == 1, refused.stderr[-2000:]
        assert "cannot join the Ray cluster" in refused.stderr and "Token authentication" in refused.stderr
        assert not list((tmp_path / "sweep").glob("*/run.json"))  # no cell started
        for _ in range(60):
            done = subprocess.run(command, cwd=tmp_path, env=env, capture_output=True, text=True, timeout=600)
            if done.returncode == 0 or "1 of 1 cells done" in done.stdout:
                break
            time.sleep(2)
        assert "1 of 1 cells done" in done.stdout, done.stdout[-2000:] + done.stderr[-2000:]
        assert (tmp_path / "sweep" / "a_macd_s0" / sweeps.DONE_FILE).is_file()
    finally:
        os.killpg(head.pid, signal.SIGKILL)
        head.wait()
        subprocess.run([str(ray), "stop", "--force"], env=env, capture_output=True, timeout=120)
    # the dead cluster's address stays behind (/tmp/ray/ray_current_cluster): a local sweep must not try to join it
    local = [c for c in command if c not in ("--address", f"127.0.0.1:{port}")]
    local[local.index("--out") + 1] = str(tmp_path / "local")
    done = subprocess.run(local, cwd=tmp_path, env=env, capture_output=True, text=True, timeout=600)
    assert "1 of 1 cells done" in done.stdout, done.stdout[-2000:] + done.stderr[-2000:]


def test_pick_reuses_a_finished_cells_choice_only_when_it_still_holds(tmp_path):
    pick = load_script("tools/pick.py")
    assert pick._sweep_choice(tmp_path, 300, 8) is None  # not a sweep cell
    chosen = {"file": "checkpoints/ckpt_4.zip", "timesteps": 4, "success": 0.5, "steps": 30.0, "kept_fraction": 0.2}
    record = {"chosen": chosen, "candidates": [chosen], "pick_episodes": 300, "result": {"timesteps": 8}}
    (tmp_path / sweeps.DONE_FILE).write_text(json.dumps(record))
    assert pick._sweep_choice(tmp_path, 300, 8) == (chosen, [chosen])
    assert pick._sweep_choice(tmp_path, 100, 8) is None  # chosen on other episodes: pick.py evaluates again
    assert pick._sweep_choice(tmp_path, 300, 12) is None  # trained further after the sweep chose


def test_pick_finds_a_finished_cells_chosen_model_when_its_checkpoint_was_not_kept(tmp_path):
    from sb3_macd.runs import RunDir

    pick = load_script("tools/pick.py")
    run = RunDir(tmp_path)
    chosen = {"file": "checkpoints/ckpt_4.zip", "timesteps": 4, "success": 0.5, "steps": 30.0}
    assert pick._chosen_file(run, chosen) is None  # neither the checkpoint nor a cell's copy: pick.py stops
    (tmp_path / sweeps.DONE_FILE).write_text(json.dumps({"chosen": chosen}))
    run.chosen_model_file.write_bytes(b"zip")  # a cell restored from models/wip: its chosen model, no checkpoints
    assert pick._chosen_file(run, chosen) == run.chosen_model_file
    assert pick._chosen_file(run, {**chosen, "file": "model.zip"}) is None  # the copy is of another candidate
    (tmp_path / "checkpoints").mkdir()
    (tmp_path / "checkpoints" / "ckpt_4.zip").write_bytes(b"zip")
    assert pick._chosen_file(run, chosen) == tmp_path / "checkpoints" / "ckpt_4.zip"


def test_pick_replaces_a_shipped_model_only_when_validation_prefers_the_new_one(tmp_path, monkeypatch):
    pick = load_script("tools/pick.py")
    shipped_zip = tmp_path / "m.zip"
    assert pick._against_shipped(shipped_zip, {"success": 0.5, "steps": 30.0}, 300) is None  # nothing shipped
    shipped_zip.write_bytes(b"")
    shipped = {"chosen": {"success": 0.9, "steps": 25.0}, "validation_episodes": 300, "validation_seed": VALIDATION_SEED}
    (tmp_path / "m.best.json").write_text(json.dumps(shipped))
    assert pick._against_shipped(shipped_zip, {"success": 0.92, "steps": 40.0}, 300)[0] is True
    assert pick._against_shipped(shipped_zip, {"success": 0.9, "steps": 24.0}, 300)[0] is True  # ties: steps
    assert pick._against_shipped(shipped_zip, {"success": 0.9, "steps": 25.0}, 300)[0] is False
    assert pick._against_shipped(shipped_zip, {"success": 0.6, "steps": 20.0}, 300) == (
        False,
        "not better on 300 validation episodes: 60.0% / 20.00 steps against the shipped 90.0% / 25.00",
    )

    class Scored:  # the shipped model scored on the episodes asked for, when its record has other ones
        def summary(self):
            return {"success_mean": 95.0, "steps_mean": 22.0}

    calls = []
    monkeypatch.setattr(pick, "evaluate_saved_model", lambda path, n, seed: calls.append((path, n, seed)) or (Scored(), None))
    assert pick._against_shipped(shipped_zip, {"success": 0.94, "steps": 20.0}, 100)[0] is False
    assert calls == [(shipped_zip, 100, VALIDATION_SEED)]


def test_the_prey_choice_takes_the_prey_on_which_no_communication_is_clearly_slower_in_both_teams():
    from sb3_macd.evaluation import EpisodeResults

    study = load_script("studies/prey_choice.py")
    rng = np.random.default_rng(0)

    def record(steps_mean):
        steps = rng.normal(steps_mean, 2.0, size=300)
        return EpisodeResults("c", np.ones(300, dtype=bool), steps, -steps / 100).to_json()  # as --score stores it

    def records(none_slower):  # prey -> teams on which none takes 4 more steps than TRANSFER
        out = {}
        for prey in study.PREYS:
            for team in study.TEAMS:
                out[(prey, team, "transfer")] = record(16.0)
                out[(prey, team, "none")] = record(20.0 if team in none_slower.get(prey, ()) else 16.0)
        return out

    assert study.choose(records({"evade": study.TEAMS}))[0] == "evade"
    assert study.choose(records({"evade": study.TEAMS, "flee": study.TEAMS}))[0] == "flee"  # the default first
    prey, matters = study.choose(records({"evade": ("3v1",)}))  # in one team only: not clearly
    assert prey == "flee" and not any(matters.values())
    partial = records({})
    del partial[("evade", "7v2", "none")]
    assert study.choose(partial)[0] is None  # not every cell scored: no choice


def test_a_cell_is_offered_to_a_worker_only_once_the_cell_it_starts_from_is_done(tmp_path):
    from ray.tune.search import Searcher

    _, cells = sweeps.load_sweep(SMOKE, tmp_path)
    searcher = sweeps.ready_cells(cells, pick_episodes=2)
    first = [searcher.suggest(f"t{k}")["cell"]["id"] for k in range(4)]
    assert all(not next(c for c in cells if c.id == i).depends_on for i in first)  # the starts come first
    while (offered := searcher.suggest("busy")) not in (None, Searcher.FINISHED):
        assert not offered["cell"]["depends_on"]
    assert offered is None  # the rest wait for their starts (trials are running): no worker is held
    start = next(c for c in cells if c.id == first[0])
    waiting = next(c for c in cells if c.depends_on == start.id)
    start.run_dir.mkdir(parents=True)
    done = {"config": json.loads(json.dumps(sweeps.trial.comparable(start.config)))}
    (start.run_dir / sweeps.DONE_FILE).write_text(json.dumps(done))
    assert searcher.suggest("t9")["cell"]["id"] == waiting.id
    searcher.on_trial_complete("t1", error=True)  # a failed start releases its dependant, which fails with the reason
    assert searcher.suggest("t10")["cell"]["depends_on"] == first[1]


def test_a_search_gives_each_method_the_same_space_less_the_filters_own_settings(tmp_path):
    pytest.importorskip("ray")
    spec = tmp_path / "both.yaml"
    spec.write_text(
        "name: both\ncell: {env: navigation, methods: [macd, transfer], timesteps: 4096}\n"
        "space:\n  algo_kwargs.learning_rate: {loguniform: [1.0e-4, 1.0e-3]}\n"
        "  algo_kwargs.target_kept_fraction: {uniform: [0.3, 0.6]}\n"
    )
    _, searches = sweeps.load_searches(spec)
    assert set(searches) == {"macd", "transfer"}
    assert set(searches["macd"][1]) == {"algo_kwargs.learning_rate", "algo_kwargs.target_kept_fraction"}
    assert set(searches["transfer"][1]) == {"algo_kwargs.learning_rate"}
    assert searches["macd"][0].total_timesteps == searches["transfer"][0].total_timesteps == 4096


def test_the_coverage_trace_reads_success_steps_and_first_covered_steps_from_the_counts():
    study = load_script("studies/coverage_time.py")

    class Scenario:  # what the callback reads: the step's covered fraction, matched distances and positions
        n_agents = 3
        coverage = np.zeros(2)
        distances = np.zeros((2, 3))
        world = types.SimpleNamespace(pos=np.zeros((2, 6, 2)))  # 3 agents, then 3 landmarks

        @property
        def matched(self):
            return self.distances

    trace, scenario = study.CoverageTrace(), Scenario()
    episode_0 = [1, 1, 3]  # every landmark covered at step 3: a success, the episode ends
    episode_1 = [0, 2, 1, 2]  # 4 steps of a 4-step horizon, never all covered
    for t in range(4):
        scenario.coverage = np.array([episode_0[min(t, 2)], episode_1[t]]) / 3
        scenario.distances = np.array([[0.05, 0.15, 0.3], [0.6, 0.6, 0.05 + t]])
        # episode 0's agents walk 0.1 along x; at step 3, which ends
        # the episode, a VecEnv has reset the positions already (5.0): the path stops at step 2
        x = [0.0, 0.1, 5.0, 5.0][t]
        scenario.world.pos[0, :3] = [[x, 0.0], [x, 1.0], [x, 2.0]]
        trace(scenario, np.array([t < 3, True]))
    record = study.trace_record("c", "scripted", trace, 3, 4, None)
    assert record["success"] == [True, False] and record["steps"] == [3, 4]
    assert record["first_reach"] == [[1, 3, 3], [2, 2, -1]]  # steps to 1, 2, 3 covered; -1: never
    # step 4: episode 0 has ended with every landmark covered (1.0), episode 1 covers 2 of 3
    expected = [(1 / 3 + 0) / 2, (1 / 3 + 2 / 3) / 2, (1 + 1 / 3) / 2, (1 + 2 / 3) / 2]
    assert record["covered_fraction"] == pytest.approx(expected, abs=1e-5)
    # step 1: six running agents, at 0.05, 0.15, 0.3 and 0.6, 0.6, 0.05; step 4: episode 1's three alone
    assert record["distance_bands"][0] == pytest.approx([2 / 6, 1 / 6, 1 / 6, 2 / 6], abs=1e-4)
    assert record["distance_bands"][3] == pytest.approx([0, 0, 0, 1], abs=1e-4)
    assert record["mean_matched"][0] == pytest.approx((0.05 + 0.15 + 0.3 + 0.6 + 0.6 + 0.05) / 6, abs=1e-4)
    assert record["mean_matched"][3] == pytest.approx((0.6 + 0.6 + 3.05) / 3, abs=1e-4)
    # the successful episode's agents alone, steps 1 to 2: 0.1 each, in a straight line (the reset jump left out)
    assert record["path_length"] == pytest.approx(0.1, abs=1e-4) and record["straightness"] == pytest.approx(1.0)


def test_design_probe_tables_the_checkpoint_rules_scores_and_refuses_an_unknown_cell(tmp_path, monkeypatch):
    study = load_script("studies/design_probe.py")
    monkeypatch.setattr(study, "RECORDS", tmp_path)
    assert study.choice_lines("precision_n15") == []
    (tmp_path / "precision_n15").mkdir()
    candidates = [{"file": "model.zip", "timesteps": 300000, "success": 0.94, "steps": 26.5},
                  {"file": "best_model.zip", "timesteps": 250016, "success": 0.9667, "steps": 25.617}]  # fmt: skip
    record = {"episodes": 300, "chosen": candidates[1], "scores": candidates}
    (tmp_path / "precision_n15" / "macd.choice.json").write_text(json.dumps(record))
    row = study.choice_lines("precision_n15")[-1]
    assert row == "| macd | 300 | 96.7% / 25.62 (best_model.zip) | 250,016: 25.62 (96.7%), 300,000: 26.50 (94.0%) |"
    with pytest.raises(SystemExit):
        study.score(["precision_n15/not_a_cell"], study.benchmark_parser(None))


def test_chain_progress_tables_only_the_teams_whose_cells_all_ended(tmp_path):
    sys.path.insert(0, str(ROOT / "studies"))
    import chain_progress

    spec = tmp_path / "spec.yaml"
    spec.write_text(yaml.safe_dump({"methods": ["macd", "transfer"], "seeds": [0, 1]}))
    rng = np.random.default_rng(0)

    def cell(team, method, seed, steps_mean, where="wip"):
        folder = tmp_path / where / f"pp{team}_{method}_s{seed}"
        folder.mkdir(parents=True)
        record = {"env": "predator_prey", "team": team, "method": method, "seed": seed, "id": folder.name}
        (folder / sweeps.DONE_FILE).write_text(json.dumps({"cell": record}))
        steps = rng.normal(steps_mean, 1.0, size=20).tolist()
        episodes = {"success": [True] * 20, "steps": steps, "reward": [-s / 10 for s in steps],
                    "messages": [1.0] * 20, "candidates": [2.0] * 20}  # fmt: skip
        key = {"episodes": 20, "seed": 1_000_000, "model_sha256": "0"}
        (folder / "sweep_eval.json").write_text(json.dumps({"key": key, "episodes": episodes}))

    for method, seed in [("macd", 0), ("macd", 1), ("transfer", 0), ("transfer", 1)]:
        cell("3v1", method, seed, 15.0 if method == "macd" else 20.0)
    cell("5v2", "macd", 0, 15.0)  # the team's other cells still run: no row
    lines = chain_progress.evaluation_lines(tmp_path / "wip", spec)
    rows = [line for line in lines if line.startswith("| 3v1") or line.startswith("| 5v2")]
    assert len(rows) == 1 and rows[0].startswith("| 3v1 | 100.0 ± 0.0 | 14.9")
    assert rows[0].rstrip(" |").endswith("| = + + | 20.2")
    assert "Several seeds" in " ".join(lines) and "20 episodes per model on the evaluation seeds 1000000" in " ".join(lines)
    # a superseded MACD-RL chain that reached 3v1 only: its table has 3v1 with its cells, and no team it never ran
    cell("5v2", "macd", 1, 15.0)
    cell("5v2", "transfer", 0, 20.0)
    cell("5v2", "transfer", 1, 20.0)
    cell("3v1", "macd", 0, 25.0, where="old")
    cell("3v1", "macd", 1, 25.0, where="old")
    lines = chain_progress.evaluation_lines(tmp_path / "wip", spec, superseded=tmp_path / "old")
    rows = [line for line in lines if line.startswith("| 3v1") or line.startswith("| 5v2")]
    assert len(rows) == 1 and rows[0].startswith("| 3v1 | 100.0 ± 0.0 | 2") and "| = - - | 20.2" in rows[0]
    assert len([line for line in chain_progress.evaluation_lines(tmp_path / "wip", spec) if line.startswith("| 5v2")]) == 1
    # cells measured on other episodes cannot share a table
    stored = json.loads((tmp_path / "wip" / "pp3v1_macd_s1" / "sweep_eval.json").read_text())
    stored["key"]["episodes"] = 30
    (tmp_path / "wip" / "pp3v1_macd_s1" / "sweep_eval.json").write_text(json.dumps(stored))
    with pytest.raises(ValueError, match="different episodes or seeds"):
        chain_progress.evaluation_lines(tmp_path / "wip", spec)


def test_filter_drift_merges_a_run_read_again_and_keeps_the_runs_it_did_not_read(tmp_path, monkeypatch):
    study = load_script("studies/filter_drift.py")
    monkeypatch.setattr(study, "RECORD", tmp_path / "filter_drift.json")

    def row(run, curve, target=None, chosen=None, run_id="r1"):
        return {
            "run": run,
            "run_id": run_id,
            "env": "navigation",
            "env_kwargs": {"n_agents": 15},
            "target_kept_fraction": target,
            "curve": curve,
            "chosen_kept_fraction": chosen,
            "chosen_timesteps": None,
        }

    earlier = {"a_macd_s0": row("runs/a_macd_s0", [[100000, 0.4], [200000, 0.5]]),
               "b_macd_s0": row("runs/b_macd_s0", [[100000, 0.3]])}  # fmt: skip
    study.RECORD.write_text(json.dumps(earlier))
    # b is restored from models/wip: its logs begin at the resumed segment; a is not read at all
    (tmp_path / "b_macd_s0" / "tb").mkdir(parents=True)
    monkeypatch.setattr(study, "read_run", lambda run: row("runs/b_macd_s0", [[200000, 0.35], [300000, 0.2]], chosen=0.25))
    study.record([tmp_path / "b_macd_s0"])
    rows = json.loads(study.RECORD.read_text())
    assert rows["a_macd_s0"] == earlier["a_macd_s0"]
    assert rows["b_macd_s0"]["curve"] == [[100000, 0.3], [200000, 0.35], [300000, 0.2]]
    assert rows["b_macd_s0"]["chosen_kept_fraction"] == 0.25
    # trained again with other settings: the row is replaced, not merged
    monkeypatch.setattr(study, "read_run", lambda run: row("runs/b_macd_s0", [[100000, 0.6]], target=0.5))
    study.record([tmp_path / "b_macd_s0"])
    assert json.loads(study.RECORD.read_text())["b_macd_s0"]["curve"] == [[100000, 0.6]]
    # trained again with the same settings (another run in the folder, as a chain's cell run anew): replaced too
    monkeypatch.setattr(study, "read_run", lambda run: row("runs/b_macd_s0", [[200000, 0.7]], target=0.5, run_id="r2"))
    study.record([tmp_path / "b_macd_s0"])
    assert json.loads(study.RECORD.read_text())["b_macd_s0"]["curve"] == [[200000, 0.7]]
    # superseded first: the old run keeps its row under a label, and the new run gets its own
    study.supersede("b_macd_s0", "plain multiplier, superseded", "studies/records/old/b_macd_s0")
    monkeypatch.setattr(study, "read_run", lambda run: row("runs/b_macd_s0", [[100000, 0.8]], target=0.5, run_id="r3"))
    study.record([tmp_path / "b_macd_s0"])
    rows = json.loads(study.RECORD.read_text())
    kept = rows["b_macd_s0 (plain multiplier, superseded)"]
    assert kept["curve"] == [[200000, 0.7]] and kept["run"] == "studies/records/old/b_macd_s0"
    assert rows["b_macd_s0"]["curve"] == [[100000, 0.8]]
    with pytest.raises(SystemExit, match="no row 'c_macd_s0'"):
        study.supersede("c_macd_s0", "x", "y")
    # a sweep restored on a new machine, no cell logging yet: nothing is read and the record stays as it was
    before = study.RECORD.read_text()
    (tmp_path / "restored" / "c_macd_s0").mkdir(parents=True)
    study.record([tmp_path / "restored"])
    assert study.RECORD.read_text() == before
    with pytest.raises(SystemExit, match="found no folder"):
        study.record([tmp_path / "no_such_sweep"])


def test_the_update_drift_study_tables_the_first_updates_and_the_probes():
    study = load_script("studies/update_drift.py")
    first = {"a": [{"approx_kl": 0.876, "epochs": 10, "clip_fraction": 0.1, "grad_norm": 700.0, "gate_grad_norm": 699.9,
                    "edge_flips": 0.02, "approx_kl_flipped": 0.4, "approx_kl_other": float("nan")},
                   {"approx_kl": 0.014, "epochs": 3, "clip_fraction": 0.1, "grad_norm": 900.0, "gate_grad_norm": 899.9,
                    "edge_flips": 0.01, "approx_kl_flipped": 0.2, "approx_kl_other": 0.3}],
             "TRANSFER": [{"approx_kl": 0.015, "epochs": 10, "clip_fraction": 0.1, "grad_norm": 0.87}]}  # fmt: skip
    probe = {"evaluations": [{"timesteps": 100000, "success": 1.0, "steps": 15.32}], "train/approx_kl": [0.01, 0.06],
             "chosen": {"file": "best_model.zip", "success": 1.0, "steps": 15.91}}  # fmt: skip
    table = study.lines({"first_updates": first, "machine": "m", "runs": {"probe": probe}})
    assert "| a | 0.876 0.014 | 0.876 | 10 3 | 800.00 | 799.90 | 0.0150 | 0.300 | 0.300 |" in table
    assert "| TRANSFER | 0.015 | 0.015 | 10 | 0.87 | - | - | - | - |" in table
    assert table[-1] == "| probe | 100% / 15.32 | - | 100.0% / 15.91 | 2 | 0.0350 | 0.060 | 50% |"


def test_the_cognition_noise_study_tables_evaluations_and_update_sizes():
    study = load_script("studies/cognition_noise.py")
    row = {"run": "runs/x", "evaluations": [{"timesteps": 100000, "success": 0.88, "steps": 41.92}],
           "train/approx_kl": [0.01, 0.02, 0.3, 0.004], "train/clip_fraction": [0.1, 0.2, 0.3, 0.05]}  # fmt: skip
    starts = {"macd": {"success": 100.0, "steps": 15.64}}
    table = study.lines({"runs": {"probe": row}, "starts": starts})
    assert table[-3] == "| probe | 88% / 41.92 | - | 4 | 0.0150 | 0.300 | 25% | 0.150 |"
    assert table[-1].endswith("validation episodes): macd 100% / 15.64.")


def test_the_nav29_budget_rule_chooses_on_the_window_and_breaks_ties_by_steps():
    study = load_script("studies/nav29_budget.py")

    def run(*points):  # (timesteps, success, steps)
        evaluations = [{"timesteps": t, "success": s, "steps": n, "wall_time_min": t / 1e4} for t, s, n in points]
        return {"evaluations": evaluations, "comm/kept_edge_fraction": [0.5] * len(points),
                "comm/lagrange_multiplier": [None] * len(points)}  # fmt: skip

    nobudget, pi = study.ARMS
    # the 100k point and the points past the last common one are outside the window
    record = {"runs": {nobudget: run((100_000, 0.0, 50), (200_000, 0.90, 30), (300_000, 0.90, 30), (400_000, 0.0, 50)),
                       pi: run((100_000, 1.0, 20), (200_000, 0.86, 25), (300_000, 0.88, 25))}}  # fmt: skip
    decision = study.choose(record)
    assert decision["window"] == [200_000, 300_000]
    assert decision["chosen"] == nobudget  # 90% against 87%: more than 2 points
    record["runs"][pi] = run((200_000, 0.89, 25), (300_000, 0.89, 25))
    assert study.choose(record)["chosen"] == pi  # within 2 points: fewer steps
    table = study.lines(record)
    assert f"| {pi} | 200,000 | 20 | 89% / 25.00 | 0.50 | - |" in table
    assert table[-1].startswith(f"Chosen: **{pi}**")
    record["runs"][pi] = run((100_000, 0.89, 25))
    assert study.lines(record)[-1].startswith("No choice yet")


def test_compute_trend_recovers_a_power_law_above_the_floor_and_projects_it():
    study = load_script("studies/compute_trend.py")
    floor, scale, b = 11.0, 400.0, 0.5  # steps = F + A t^-b, the gap halving every 2 doublings (b = 0.5)
    evaluations = [{"timesteps": t, "steps": floor + scale * (t / 1e5) ** -b} for t in range(100_000, 4_000_001, 100_000)]
    fit = study.exponent(evaluations, floor, 2_000_000, 4_000_000)
    assert fit["points"] == 20 and abs(fit["b"] - b) < 1e-9 and fit["se"] < 1e-9
    start = evaluations[-1]["steps"]
    projected = study.project(start, floor, fit, 10.0)["steps"]
    assert abs(projected - (floor + scale * (4e7 / 1e5) ** -b)) < 1e-9  # the curve itself, 10x further on
    # a fit that does not shrink the gap projects no change; a point at or below the floor is left out of the fit
    flat = study.exponent([{"timesteps": t, "steps": 30.0 + t / 1e7} for t in (1e6, 2e6, 3e6, 4e6)], floor, 0, 4e6)
    assert flat["b"] < 0 and study.project(30.4, floor, flat, 10.0)["steps"] == 30.4
    below = [*evaluations[-5:], {"timesteps": 4_000_000, "steps": floor}]
    assert study.exponent(below, floor, 3_500_000, 4_000_000)["points"] == 5
    assert study.exponent(evaluations[:2], floor, 0, 4e6) is None  # 2 points: no line


def _fake_cell(folder, depends_on=None, chosen_steps=400, minutes=10.0, start=0):
    """A finished sweep cell's folder as the sweep leaves it: its records and its chosen model (bytes)."""
    folder.mkdir(parents=True)
    chosen = {"file": "best_model.zip", "timesteps": chosen_steps, "success": 1.0, "steps": 20.0}
    record = {"cell": {"depends_on": depends_on}, "chosen": chosen, "candidates": [chosen], "pick_episodes": 300,
              "result": {"timesteps": 600, "wall_time_min": minutes}}  # fmt: skip
    (folder / sweeps.DONE_FILE).write_text(json.dumps(record))
    segments = [{"from_timesteps": start, "to_timesteps": 600}]
    training = {"timesteps": 600, "wall_time_min": minutes, "machine": "m", "segments": segments}
    (folder / "training.json").write_text(json.dumps(training))
    (folder / "config.yaml").write_text("env: predator_prey\n")
    (folder / "evaluations.jsonl").write_text("{}\n")
    (folder / "best_model.zip").write_bytes(folder.name.encode())
    return chosen


def test_a_shipped_chain_cell_adds_up_its_chain_and_keeps_its_candidates(tmp_path):
    from sb3_macd.runs import RunDir

    pick = load_script("tools/pick.py")
    _fake_cell(tmp_path / "a", chosen_steps=300, minutes=10.0)
    _fake_cell(tmp_path / "b", depends_on="a", chosen_steps=500, minutes=20.0)
    chosen = _fake_cell(tmp_path / "c", depends_on="b", chosen_steps=400, minutes=30.0)
    run = RunDir(tmp_path / "c")
    stages = pick.chain_stages(run)
    assert [(s["run"], s["timesteps"], s["wall_time_min"]) for s in stages] == [
        (str(tmp_path / "a"), 300, 10.0),
        (str(tmp_path / "b"), 500, 20.0),
    ]
    assert pick.chain_stages(RunDir(tmp_path / "a")) == []
    models = tmp_path / "models"
    models.mkdir()
    print(pick.ship(run, "team_macd", chosen, [chosen, {**chosen, "steps": 25.0}], stages, 300, models=models, against="x"))
    assert (models / "team_macd.zip").read_bytes() == b"c"
    train = json.loads((models / "team_macd.train.json").read_text())
    assert (train["timesteps"], train["wall_time_min"]) == (300 + 500 + 400, 60.0)
    best = json.loads((models / "team_macd.best.json").read_text())
    assert len(best["candidates"]) == 2 and best["against"] == "x"  # the verdict no longer replaces the candidates


def test_a_team_ships_whole_only_when_its_joint_validation_score_beats_the_replaced_teams(tmp_path, monkeypatch):
    team = load_script("tools/pick_team.py")
    sweep = tmp_path / "sweep"
    for method in ("macd", "transfer", "none"):
        _fake_cell(sweep / f"pp7v4_{method}_s0")
    rivals = tmp_path / "old"
    rivals.mkdir()
    for method in ("macd", "transfer"):
        (rivals / f"t_evade_{method}.zip").write_bytes(b"old")
    new = {"macd": 21.0, "transfer": 19.0, "none": 30.0}  # macd alone is worse than its rival: the team decides
    old = {"macd": 20.0, "transfer": 21.0}
    monkeypatch.setattr(team.pick, "_other_task", lambda rival, run: "")
    monkeypatch.setattr(team.pick, "choose", lambda run, n: ({"success": 1.0, "steps": new[run.path.name.split("_")[1]]}, []))
    monkeypatch.setattr(team.pick, "rival_score", lambda z, n: {"success": 1.0, "steps": old[z.stem.split("_")[-1]]})
    shipped = []
    monkeypatch.setattr(team.pick, "ship", lambda run, name, *a, **k: shipped.append(name) or name)
    argv = ["pick_team.py", str(sweep), "pp7v4", "t", "--against", str(rivals / "t_evade_{method}.zip")]
    monkeypatch.setattr(sys, "argv", argv)
    team.main()  # joint 20.0 steps against 20.5
    assert shipped == ["t_macd", "t_transfer", "t_none"]
    shipped.clear()
    old["transfer"] = 19.5  # joint 20.0 against 19.75: nothing ships
    with pytest.raises(SystemExit, match="stays"):
        team.main()
    assert shipped == []
    monkeypatch.setattr(sys, "argv", argv[:-1] + ["old/t_evade.zip"])  # no {method}: one-line error, no work
    with pytest.raises(SystemExit):
        team.main()
