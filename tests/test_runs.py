"""Run folders that never lose or mix data: ownership, resume, kills, signals, bad input."""

import json
import os
import pathlib
import signal
import subprocess
import sys
import time

import pytest
import yaml
from conftest import TINY_RUN as TINY
from conftest import write_run_config

from sb3_macd import MACDPPO, make_vec_env
from sb3_macd.cli import evaluate_main, train_main
from sb3_macd.runs import memory_estimate, read_jsonl, read_run_state, truncate_evaluations
from sb3_macd.training import TrainConfig

ROOT = pathlib.Path(__file__).resolve().parent.parent


def write_config(tmp_path, name="tiny.yaml", **changes):
    return write_run_config(tmp_path, name, **{"checkpoint_freq": 64, "eval_episodes": 2, **changes})


def cli(*args, cwd):
    return subprocess.run([sys.executable, str(ROOT / "train.py"), *args], cwd=cwd, capture_output=True, text=True)


def test_a_folder_holding_a_run_is_refused_and_a_failed_call_writes_nothing(tmp_path, capsys):
    config = write_config(tmp_path)
    out = tmp_path / "run"
    assert train_main(["--config", str(config), "--out", str(out), "--no-progress"]) == 0
    before = {p: p.read_bytes() for p in out.rglob("*") if p.is_file()}
    for extra in ([], ["--n-agents", "0"]):
        with pytest.raises(SystemExit) as stop:
            train_main(["--config", str(config), "--out", str(out), "--no-progress", *extra])
        assert stop.value.code == 2
        assert len(capsys.readouterr().err.strip().splitlines()) == 1
    assert {p: p.read_bytes() for p in out.rglob("*") if p.is_file()} == before
    assert train_main(["--config", str(config), "--out", str(out), "--no-progress", "--overwrite", "--seed", "3"]) == 0
    assert yaml.safe_load((out / "config.yaml").read_text())["seed"] == 3
    assert len(json.loads((out / "training.json").read_text())["segments"]) == 1  # the old run's record is gone


def test_resume_continues_in_the_checkpoints_own_folder(tmp_path):
    config = write_config(tmp_path)
    (tmp_path / "runs").mkdir()
    result = cli("--config", str(config), "--out", "first", "--no-progress", "--timesteps", "128", cwd=tmp_path)
    assert result.returncode == 0, result.stderr
    # an unrelated run in the default folder must not be touched by the resume
    other = tmp_path / "runs" / "navigation_n3_macd_s0"
    other.mkdir()
    (other / "config.yaml").write_text("sentinel")
    checkpoint = tmp_path / "first" / "checkpoints" / "ckpt_128.zip"
    result = cli("--resume", str(checkpoint), "--timesteps", "256", "--change-config", "--no-progress", cwd=tmp_path)
    assert result.returncode == 0, result.stderr
    assert MACDPPO.load(tmp_path / "first" / "model.zip").num_timesteps >= 256
    assert (other / "config.yaml").read_text() == "sentinel"
    record = json.loads((tmp_path / "first" / "training.json").read_text())
    assert len(record["segments"]) == 2 and record["total_wall_time_min"] >= record["segments"][0]["minutes"]


def test_a_flag_that_changes_a_resumed_runs_config_is_refused_or_recorded(tmp_path, capsys):
    config = write_config(tmp_path)
    out = tmp_path / "run"
    assert train_main(["--config", str(config), "--out", str(out), "--no-progress"]) == 0
    checkpoint = str(out / "checkpoints" / "ckpt_128.zip")
    before = {p: p.read_bytes() for p in out.rglob("*") if p.is_file()}
    for flags in (["--n-agents", "4"], ["--seed", "5"], ["--eval-freq", "32"]):
        with pytest.raises(SystemExit) as stop:
            train_main(["--resume", checkpoint, "--no-progress", *flags])
        err = capsys.readouterr().err.strip()
        assert stop.value.code == 2 and len(err.splitlines()) == 1 and "--change-config" in err
    assert {p: p.read_bytes() for p in out.rglob("*") if p.is_file()} == before  # nothing written
    assert train_main(["--resume", checkpoint, "--no-progress", "--threads", "1"]) == 0  # threads are free
    assert train_main(["--resume", checkpoint, "--no-progress", "--n-agents", "4", "--change-config"]) == 0
    segment = json.loads((out / "training.json").read_text())["segments"][-1]
    assert segment["config_changes"]["env_kwargs.n_agents"] == [3, 4]
    assert yaml.safe_load((out / "config.yaml").read_text())["env_kwargs"]["n_agents"] == 4


def test_stop_steps_ends_a_run_only_once_success_and_steps_both_meet_it(tmp_path):
    config = write_config(tmp_path, total_timesteps=256, eval_freq=64)
    out = tmp_path / "run"
    # steps can never be below 1: the run goes on to its budget although success 0.01 is met at once
    argv = ["--config", str(config), "--out", str(out), "--no-progress", "--stop-success", "0.01", "--stop-steps", "0.5"]
    assert train_main(argv) == 0
    assert json.loads((out / "training.json").read_text()).get("stopped_by") != "stop_success"
    with pytest.raises(ValueError, match="comes with stop_success"):
        TrainConfig(stop_steps=20.0)


def test_resume_refuses_what_it_cannot_do_exactly(tmp_path, capsys):
    config = write_config(tmp_path)
    out = tmp_path / "run"
    assert train_main(["--config", str(config), "--out", str(out), "--no-progress"]) == 0
    lonely = tmp_path / "lonely.zip"
    lonely.write_bytes((out / "model.zip").read_bytes())
    for argv, message in (
        (["--resume", str(lonely)], "no config.yaml"),
        (["--resume", str(lonely), "--config", str(config)], "not a run folder"),
        (["--resume", str(out / "model.zip"), "--init-from", str(out / "model.zip")], "only one of them"),
    ):
        with pytest.raises(SystemExit) as stop:
            train_main(argv)
        assert stop.value.code == 2 and message in capsys.readouterr().err


def test_checkpoints_are_one_archive_with_normaliser_and_run_state(tmp_path):
    config = write_config(tmp_path)
    assert train_main(["--config", str(config), "--out", str(tmp_path / "run"), "--no-progress"]) == 0
    checkpoint = tmp_path / "run" / "checkpoints" / "ckpt_128.zip"
    state = read_run_state(checkpoint)
    assert state["timesteps"] == MACDPPO.load(checkpoint).num_timesteps and "wall_time_min" in state
    assert not list((tmp_path / "run").rglob("*.normalizer.json")) and not list((tmp_path / "run").rglob("*.pkl"))
    from stable_baselines3 import PPO

    PPO.load(checkpoint)  # still an ordinary SB3 zip


def _wait_for_new_checkpoint(out, known, timeout=120.0):
    deadline = time.time() + timeout
    while time.time() < deadline:
        if out.exists() and {p.name for p in (out / "checkpoints").glob("ckpt_*.zip")} - known:
            return
        time.sleep(0.05)
    raise AssertionError("no new checkpoint appeared")


def _wait_for(path_glob, root, timeout=120.0):
    deadline = time.time() + timeout
    while time.time() < deadline:
        if list(root.glob(path_glob)):
            return
        time.sleep(0.05)
    raise AssertionError(f"{path_glob} never appeared under {root}")


def test_an_evaluation_line_a_kill_cut_short_is_left_out_and_a_bad_line_is_an_error(tmp_path):
    path = tmp_path / "evaluations.jsonl"
    path.write_text('{"timesteps": 100}\n{"timesteps": 200}\n{"timeste')  # killed mid-append
    assert [r["timesteps"] for r in read_jsonl(path)] == [100, 200]
    path.write_text('{"timesteps": 100}\n{"timesteps": 200}')  # whole, only its newline missing
    assert [r["timesteps"] for r in read_jsonl(path)] == [100, 200]
    path.write_text('{"timesteps": 100}\n{"timeste\n{"timesteps": 300}\n')
    with pytest.raises(json.JSONDecodeError):
        read_jsonl(path)


@pytest.mark.parametrize("delays", [(0.0, 0.7), (0.3, 1.5)])
def test_kill_9_at_any_moment_loses_at_most_a_checkpoint_interval(tmp_path, delays):
    total = 1536
    config = write_config(tmp_path, total_timesteps=total, checkpoint_freq=128, eval_freq=128, eval_episodes=1)
    out = tmp_path / "run"
    argv = [sys.executable, str(ROOT / "train.py"), "--config", str(config), "--out", str(out), "--no-progress"]
    for delay in delays:  # start (or resume), wait for a new checkpoint, then kill -9 a moment later
        resume = (
            sorted((out / "checkpoints").glob("*.zip"), key=lambda p: read_run_state(p)["timesteps"]) if out.exists() else []
        )
        command = [sys.executable, str(ROOT / "train.py"), "--resume", str(resume[-1]), "--no-progress"] if resume else argv
        process = subprocess.Popen(command, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        _wait_for_new_checkpoint(out, {p.name for p in resume})
        time.sleep(delay)
        process.send_signal(signal.SIGKILL)
        process.wait()
        # What the kill loses: the steps the killed process had reached (its last evaluation) beyond the newest
        # checkpoint, which is where the next segment resumes.
        saved = max(read_run_state(p)["timesteps"] for p in (out / "checkpoints").glob("*.zip"))
        evaluations = out / "evaluations.jsonl"
        lines = evaluations.read_text().splitlines() if evaluations.is_file() else []
        reached = max([json.loads(line)["timesteps"] for line in lines] + [saved])
        assert 0 <= reached - saved <= 128, (reached, saved)  # checkpoint_freq=128
    checkpoints = sorted((out / "checkpoints").glob("*.zip"), key=lambda p: read_run_state(p)["timesteps"])
    last = read_run_state(checkpoints[-1])["timesteps"]
    result = subprocess.run(
        [sys.executable, str(ROOT / "train.py"), "--resume", str(checkpoints[-1]), "--no-progress"],
        capture_output=True,
        text=True,
    )
    assert result.returncode == 0, result.stderr
    assert not list(out.rglob("*.tmp"))
    final = MACDPPO.load(out / "model.zip")
    assert total <= final.num_timesteps < total + 64  # the budget, to within one rollout (4 envs x 16 steps)
    assert last < final.num_timesteps or last >= total  # a kill after the budget's last checkpoint leaves none to do
    steps = [json.loads(line)["timesteps"] for line in (out / "evaluations.jsonl").read_text().splitlines()]
    assert steps == sorted(set(steps)), steps  # no evaluation twice
    record = json.loads((out / "training.json").read_text())
    assert len(record["segments"]) == len(delays) + 1 and record["timesteps"] == final.num_timesteps
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    (events,) = (out / "tb").glob("run_*")  # one TensorBoard run, continued by every segment
    accumulator = EventAccumulator(str(events))
    accumulator.Reload()
    tb_steps = [e.step for e in accumulator.Scalars("train/value_loss")]
    assert tb_steps == sorted(set(tb_steps)), tb_steps  # the killed segments' later events are purged


def test_evaluation_log_reads_and_truncates_by_timesteps(tmp_path):
    assert read_jsonl(tmp_path / "evaluations.jsonl") == []  # no evaluation yet
    (tmp_path / "evaluations.jsonl").write_text('{"timesteps": 100}\n\n{"timesteps": 200}\n{"timesteps": 300}\n')
    assert [r["timesteps"] for r in read_jsonl(tmp_path / "evaluations.jsonl")] == [100, 200, 300]
    truncate_evaluations(tmp_path, 200)
    assert [r["timesteps"] for r in read_jsonl(tmp_path / "evaluations.jsonl")] == [100, 200]


def test_a_stale_temporary_file_is_cleaned_and_never_read(tmp_path):
    config = write_config(tmp_path, total_timesteps=128)
    out = tmp_path / "run"
    assert train_main(["--config", str(config), "--out", str(out), "--no-progress"]) == 0
    (out / "checkpoints" / "ckpt_192.zip.tmp").write_bytes(b"PK\x03\x04half a zip")  # a kill during a write
    resume = ["--resume", str(out / "checkpoints" / "ckpt_128.zip"), "--timesteps", "192", "--change-config"]
    assert train_main([*resume, "--no-progress"]) == 0
    assert not list(out.rglob("*.tmp"))


@pytest.mark.parametrize("signum", [signal.SIGTERM, signal.SIGHUP])
def test_sigterm_and_sighup_save_like_ctrl_c(tmp_path, signum):
    config = write_config(tmp_path, total_timesteps=100_000, checkpoint_freq=64)
    out = tmp_path / "run"
    process = subprocess.Popen(
        [sys.executable, str(ROOT / "train.py"), "--config", str(config), "--out", str(out), "--no-progress"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    _wait_for("checkpoints/ckpt_*.zip", out)
    process.send_signal(signum)
    process.send_signal(signum)  # a second signal while saving must not lose the checkpoint
    _, stderr = process.communicate(timeout=120)
    assert process.returncode == 130
    (interrupted,) = (out / "checkpoints").glob("interrupted_*.zip")
    assert f"--resume {interrupted}" in stderr and f"--resume {interrupted}" in (out / "run.log").read_text()
    assert signal.Signals(signum).name in (out / "run.log").read_text()
    assert read_run_state(interrupted)["timesteps"] == MACDPPO.load(interrupted).num_timesteps


def test_a_pipe_whose_reader_goes_away_stops_the_run_with_its_checkpoint(tmp_path):
    """``train.py 2>&1 | tee log``, then the reader dies: the progress bar's next write finds the pipe broken."""
    config = write_config(tmp_path, total_timesteps=100_000, checkpoint_freq=64)
    out = tmp_path / "run"
    command = [sys.executable, str(ROOT / "train.py"), "--config", str(config), "--out", str(out)]
    process = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.STDOUT)
    _wait_for("checkpoints/ckpt_*.zip", out)
    process.stdout.close()  # the reader closes its end under the process
    assert process.wait(timeout=120) == 130
    (interrupted,) = (out / "checkpoints").glob("interrupted_*.zip")
    log = (out / "run.log").read_text()
    assert "broken output pipe" in log and f"--resume {interrupted}" in log
    assert read_run_state(interrupted)["timesteps"] == MACDPPO.load(interrupted).num_timesteps


def test_memory_estimate_grows_with_the_square_of_the_team():
    small = memory_estimate(TrainConfig.from_dict({**TINY, "env_kwargs": {"n_agents": 10}}), 36)["total"]
    large = memory_estimate(TrainConfig.from_dict({**TINY, "env_kwargs": {"n_agents": 100}}), 36)["total"]
    assert 50 < large / small < 150


def _macd_model(tmp_path):
    model = MACDPPO("MACDPolicy", make_vec_env("navigation", 1, n_agents=3), seed=0, policy_kwargs=TINY["policy_kwargs"])
    model.save(tmp_path / "macd.zip")
    return tmp_path / "macd.zip"


def _broken(tmp_path, name, text):
    path = tmp_path / name
    path.write_text(text)
    return path


@pytest.mark.parametrize(
    "make_args, message",
    [
        (lambda t: ["--config", str(_broken(t, "b.yaml", "env: [navigation\n"))], "not valid YAML"),
        (lambda t: ["--config", str(write_config(t, env_kwargs=[1, 2]))], "env_kwargs must be a mapping"),
        (lambda t: ["--config", str(write_config(t, algo_kwargs={"n_stepz": 16}))], "unknown algo_kwargs ['n_stepz']"),
        (lambda t: ["--config", str(write_config(t, algo_kwargs={"n_steps": "many"}))], "algo_kwargs"),
        (lambda t: ["--config", str(write_config(t, algo_kwargs={"batch_size": 0}))], "algo_kwargs"),
        (lambda t: ["--config", str(write_config(t, policy_kwargs={"hidden": 8}))], "unknown policy_kwargs ['hidden']"),
        (lambda t: ["--config", str(write_config(t, policy_kwargs={"comm": "telepathy"}))], "comm"),
        (lambda t: ["--config", str(write_config(t)), "--timesteps", "inf"], "finite step count"),
        (lambda t: ["--config", str(write_config(t)), "--threads", "-1"], "whole number >= 1"),
        (lambda t: ["--config", str(write_config(t)), "--stop-success", "95"], "stop_success must be a success rate"),
        (lambda t: ["--config", str(write_config(t)), "--max-minutes", "0"], "max_minutes must be > 0"),
        (lambda t: ["--n-agents", "500"], "GiB"),  # the shipped config's n_envs and batch size
        (
            lambda t: ["--config", str(write_config(t)), "--init-from", str(ROOT / "models" / "predator_prey_3v1_macd.zip")],
            "trained on predator_prey",
        ),  # fmt: skip
        (
            lambda t: ["--config", str(write_config(t, method="transfer")), "--init-from", str(_macd_model(t))],
            "does not match",
        ),  # fmt: skip
        (
            lambda t: ["--config", str(write_config(t)), "--init-from", str(_broken(t, "cut.zip", "PK\x03\x04"))],
            "not a readable SB3 model zip",
        ),  # fmt: skip
    ],
)
def test_bad_inputs_are_one_line_errors_before_any_work(tmp_path, capsys, make_args, message):
    out = tmp_path / "out"
    with pytest.raises(SystemExit) as stop:
        train_main([*make_args(tmp_path), "--out", str(out), "--no-progress"])
    err = capsys.readouterr().err
    assert stop.value.code == 2, err
    assert len(err.strip().splitlines()) == 1 and message in err, err
    assert not out.exists()


def test_a_baseline_from_another_scenario_is_refused(capsys):
    with pytest.raises(SystemExit) as stop:
        evaluate_main([str(ROOT / "models" / "navigation_n6_transfer.zip"), "--episodes", "1",
                       "--baseline", str(ROOT / "models" / "predator_prey_3v1_transfer.zip")])  # fmt: skip
    assert stop.value.code == 2 and "one scenario" in capsys.readouterr().err


def test_a_model_from_another_scenario_is_refused_even_when_widths_match(tmp_path):
    model = MACDPPO("MACDPolicy", make_vec_env("navigation", 1, n_agents=3), seed=0)
    model.scenario_config = {"env": "predator_prey", "env_kwargs": {}, "method": "macd", "stage": 0}
    model.save(tmp_path / "m.zip")
    with pytest.raises(ValueError, match="trained on predator_prey"):
        MACDPPO.load(tmp_path / "m.zip", env=make_vec_env("navigation", 1, n_agents=3))
    assert os.path.exists(tmp_path / "m.zip")


def test_a_run_folder_names_its_files_in_one_place(tmp_path):
    from sb3_macd.runs import RUN_CONTENT, RunDir

    run = RunDir(tmp_path)
    named = [run.run_file, run.config_file, run.model_file, run.best_model_file, run.best_record_file,
             run.checkpoints_dir, run.evaluations_file, run.training_file]  # fmt: skip
    assert {p.name for p in named} <= set(RUN_CONTENT) and all(p.parent == tmp_path for p in named)
    for steps in (1000, 200, 30):  # by timesteps, not by name
        (run.checkpoints_dir / f"ckpt_{steps}.zip").parent.mkdir(exist_ok=True)
        (run.checkpoints_dir / f"ckpt_{steps}.zip").write_bytes(b"")
    (run.checkpoints_dir / "interrupted_500.zip").write_bytes(b"")
    assert [p.name for p in run.checkpoints()] == ["ckpt_30.zip", "ckpt_200.zip", "ckpt_1000.zip"]
    assert run.sweep_cell() is None and run.evaluations() == []
    run.sweep_cell_file.write_text(json.dumps({"result": {"timesteps": 3}}))
    assert run.sweep_cell() == {"result": {"timesteps": 3}}
