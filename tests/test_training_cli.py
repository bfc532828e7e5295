"""train.py and evaluate.py end to end, with tiny budgets."""

import json
import os
import signal
import subprocess
import sys

import numpy as np
import pytest
import yaml

from sb3_macd import MACDPPO, joint_agents_v0, make_vec_env, parallel_env
from sb3_macd.cli import evaluate_main, train_main
from sb3_macd.evaluation import EVAL_SEED, EpisodeResults, results_table, run_episodes, welch_mark
from sb3_macd.training import (
    CONFIG_DIR,
    METHODS,
    StopOnRequest,
    TrainConfig,
    build_model,
    load_config,
    load_scenario_config,
    model_candidates,
)


def train_tiny(config, out, *extra):
    return train_main(["--config", str(config), "--out", str(out), "--no-progress", *extra])


def test_train_writes_a_loadable_zip_config_checkpoints_and_evaluations(tiny_config, tmp_path):
    out = tmp_path / "run"
    assert train_tiny(tiny_config, out) == 0
    model = MACDPPO.load(out / "model.zip")
    assert model.num_timesteps >= 256
    assert yaml.safe_load((out / "config.yaml").read_text())["env_kwargs"]["n_agents"] == 3
    assert load_scenario_config(out / "model.zip")["env"] == "navigation"
    assert (out / "best_model.zip").exists() and list((out / "checkpoints").glob("ckpt_*.zip"))
    evaluations = [json.loads(line) for line in (out / "evaluations.jsonl").read_text().splitlines()]
    assert len(evaluations) >= 3 and {"success", "steps", "reward", "timesteps"} <= set(evaluations[0])
    assert list((out / "tb").rglob("events.out.tfevents*"))
    assert json.loads((out / "training.json").read_text())["timesteps"] == model.num_timesteps


def test_resume_continues_the_timestep_count(tiny_config, tmp_path):
    out = tmp_path / "run"
    assert train_tiny(tiny_config, out) == 0
    checkpoint = sorted((out / "checkpoints").glob("ckpt_*.zip"))[0]
    done = MACDPPO.load(checkpoint).num_timesteps
    resume = ["--resume", str(checkpoint), "--timesteps", "512", "--change-config"]
    assert train_main([*resume, "--out", str(out), "--no-progress"]) == 0
    resumed = MACDPPO.load(out / "model.zip")
    assert done < 512 <= resumed.num_timesteps < 512 + 64 + 1
    # the learning-rate schedule carries on: lin_1e-3 at about 1/512 remaining progress
    assert resumed.learning_rate(0.0) == 0.0 and resumed.policy.optimizer.param_groups[0]["lr"] < 1e-3 * 0.2


def test_interrupted_run_leaves_a_loadable_checkpoint(tiny_config, tmp_path, monkeypatch):
    original = StopOnRequest._on_step

    def interrupt_later(self):
        if self.model.num_timesteps >= 96 and not self.stop:
            os.kill(os.getpid(), signal.SIGINT)  # Ctrl-C, twice in a row: the second must not lose the checkpoint
            os.kill(os.getpid(), signal.SIGINT)
        return original(self)

    monkeypatch.setattr(StopOnRequest, "_on_step", interrupt_later)
    assert train_tiny(tiny_config, tmp_path / "run") == 130
    (checkpoint,) = (tmp_path / "run" / "checkpoints").glob("interrupted_*.zip")
    assert MACDPPO.load(checkpoint).num_timesteps >= 96
    assert not list((tmp_path / "run" / "checkpoints").glob("*.tmp"))


def test_curriculum_moves_through_team_sizes_and_init_from_warm_starts(tiny_config, tmp_path):
    config = yaml.safe_load(tiny_config.read_text())
    config["curriculum_threshold"] = 0.0  # every evaluation passes: move on at the first one
    path = tmp_path / "curriculum.yaml"
    path.write_text(yaml.safe_dump(config))
    assert train_tiny(path, tmp_path / "cur", "--curriculum", "2,3", "--timesteps", "512") == 0
    final = MACDPPO.load(tmp_path / "cur" / "model.zip")
    assert final.observation_space["obs"].shape[0] == 3
    assert load_scenario_config(tmp_path / "cur" / "model.zip")["stage"] == 1
    teams = {json.loads(line)["team_size"] for line in (tmp_path / "cur" / "evaluations.jsonl").read_text().splitlines()}
    assert teams == {2, 3}
    assert (
        train_tiny(tiny_config, tmp_path / "warm", "--init-from", str(tmp_path / "cur" / "model.zip"), "--n-agents", "5") == 0
    )
    warm = MACDPPO.load(tmp_path / "warm" / "model.zip")
    assert warm.observation_space["obs"].shape[0] == 5


def test_a_run_stops_at_its_success_target_or_its_time_budget(tiny_config, tmp_path):
    """``stop_success`` ends the last stage at the first evaluation that reaches it (not an earlier stage);
    ``max_minutes`` ends the run once that much wall-clock produced the model; both say so in training.json."""
    config = yaml.safe_load(tiny_config.read_text())
    path = tmp_path / "stop.yaml"
    # every evaluation succeeds (patched): the rule, not learning, is tested
    path.write_text(yaml.safe_dump({**config, "curriculum_threshold": 0.0, "stop_success": 1.0}))
    with pytest.MonkeyPatch.context() as patch:
        patch.setattr("sb3_macd.training.callbacks.run_episodes", _always_successful(run_episodes))
        assert train_tiny(path, tmp_path / "hit", "--curriculum", "2,3", "--timesteps", "4096") == 0
    record = json.loads((tmp_path / "hit" / "training.json").read_text())
    evaluations = [json.loads(line) for line in (tmp_path / "hit" / "evaluations.jsonl").read_text().splitlines()]
    assert record["stopped_by"] == "stop_success" and record["team_size"] == 3
    assert [e["team_size"] for e in evaluations] == [2, 3]  # stage 1 passed at its first evaluation, then stopped
    assert record["timesteps"] < 4096
    assert train_tiny(tiny_config, tmp_path / "late", "--timesteps", "10000000", "--max-minutes", "0.05") == 0
    record = json.loads((tmp_path / "late" / "training.json").read_text())
    assert record["stopped_by"] == "max_minutes" and record["timesteps"] < 10_000_000
    assert 0.05 <= record["wall_time_min"] < 1.0
    minutes = [
        json.loads(line)["wall_time_min"] for line in (tmp_path / "late" / "evaluations.jsonl").read_text().splitlines()
    ]
    assert minutes == sorted(minutes) and minutes[-1] <= record["wall_time_min"]


def _always_successful(run_episodes):
    def run(*args, **kwargs):
        result = run_episodes(*args, **kwargs)
        result.success[:] = True
        return result

    return run


def hand_run(model, episodes, n_agents, max_steps):
    """The evaluation protocol by hand, through the PettingZoo env and the joint wrapper."""
    success, steps, reward = [], [], []
    for k in range(episodes):
        env = joint_agents_v0(parallel_env("navigation", n_agents=n_agents, max_steps=max_steps))
        obs, _ = env.reset(seed=EVAL_SEED + k)
        total, t, done = 0.0, 0, False
        while not done:
            action, _ = model.predict(obs, deterministic=True)
            obs, r, terminated, truncated, info = env.step(action)
            total, t, done = total + r, t + 1, terminated or truncated
        success.append(info["success"])
        steps.append(t)
        reward.append(total / t)
    return np.array(success) * 100.0, np.array(steps), np.array(reward)


def test_evaluate_table_matches_a_hand_run(tiny_config, tmp_path, capsys):
    assert train_tiny(tiny_config, tmp_path / "run") == 0
    capsys.readouterr()
    model_path = tmp_path / "run" / "model.zip"
    assert evaluate_main([str(model_path), "--episodes", "6", "--format", "json", "--out", str(tmp_path / "e.json")]) == 0
    (row,) = json.loads(capsys.readouterr().out)
    success, steps, reward = hand_run(MACDPPO.load(model_path), 6, n_agents=3, max_steps=20)
    assert row["episodes"] == 6
    assert row["success mean"] == pytest.approx(success.mean(), abs=1e-3)
    assert row["steps mean"] == pytest.approx(steps.mean(), abs=1e-3)
    assert row["steps std"] == pytest.approx(steps.std(), abs=1e-3)
    assert row["reward mean"] == pytest.approx(reward.mean(), abs=1e-3)
    assert row["reward std"] == pytest.approx(reward.std(), abs=1e-3)
    saved = json.loads((tmp_path / "e.json").read_text())[0]
    np.testing.assert_allclose(saved["episodes"]["steps"], steps)
    # markdown: one header, one separator, one row per model; a model can run at another team size
    assert evaluate_main([str(model_path), str(model_path), "--episodes", "2", "--n-agents", "5"]) == 0
    lines = capsys.readouterr().out.strip().splitlines()
    assert len(lines) == 4 and "success mean" in lines[0]


def test_render_and_attention_outputs(tiny_config, tmp_path):
    assert train_tiny(tiny_config, tmp_path / "run") == 0
    gif, png = tmp_path / "e.gif", tmp_path / "a.png"
    assert (
        evaluate_main([str(tmp_path / "run" / "model.zip"), "--episodes", "1", "--render", str(gif), "--attention", str(png)])
        == 0
    )
    assert gif.stat().st_size > 1000 and png.stat().st_size > 1000


def test_welch_marks_on_constructed_samples():
    rng = np.random.default_rng(0)
    low, high = rng.normal(0.0, 1.0, 100), rng.normal(1.0, 1.0, 100)
    assert welch_mark(high, low, higher_is_better=True) == "+"
    assert welch_mark(low, high, higher_is_better=True) == "-"
    assert welch_mark(high, low, higher_is_better=False) == "-"  # e.g. more steps is worse
    assert welch_mark(low, low + rng.normal(0, 0.01, 100), higher_is_better=True) == "="
    assert welch_mark(np.ones(10), np.ones(10), higher_is_better=True) == "="
    assert welch_mark(np.ones(10), np.zeros(10), higher_is_better=True) == "+"
    a = EpisodeResults("a", np.ones(50, bool), np.full(50, 10), rng.normal(-0.5, 0.1, 50))
    b = EpisodeResults("b", np.zeros(50, bool), np.full(50, 50), rng.normal(-0.9, 0.1, 50))
    table = results_table([a, b], baseline=b)
    assert "| a | 50 | 100.0 | 0.0 | 10.0 | 0.0 |" in table and table.endswith("| base base base |")
    assert "+ + +" in table
    back = EpisodeResults.from_json(json.loads(json.dumps(a.to_json())))  # as evaluate.py --format json writes it
    assert back.name == "a" and back.summary() == pytest.approx(a.summary(), nan_ok=True)
    assert back.success.dtype == bool


@pytest.mark.parametrize(
    "args, message",
    [
        (["train.py", "--env", "tag"], "invalid choice"),
        (["train.py", "--method", "gossip"], "invalid choice"),
        (["train.py", "--resume", "missing.zip"], "no such model file"),
        (["train.py", "--env", "navigation", "--n-predators", "3"], "does not apply to navigation"),
        (["evaluate.py", "missing.zip"], "no such model file"),
        (["tools/ship.py", "--only", "nope"], "no models/nope.zip"),
        (["tools/pick.py", "runs/missing", "name"], "not a finished run folder"),
        (["tools/pick.py", "runs/missing", "name", "--archive", "nowhere"], "has no README.md"),
    ],
)
def test_bad_arguments_give_one_line_errors(args, message):
    result = subprocess.run([sys.executable, *args], capture_output=True, text=True, timeout=120)
    assert result.returncode == 2
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and message in lines[0], result.stderr


def test_pick_archive_moves_every_file_of_the_replaced_model_and_nothing_else(tmp_path):
    sys.path.insert(0, str(CONFIG_DIR.parents[1] / "tools"))  # tools/pick.py
    import pick

    models, dest = tmp_path / "models", tmp_path / "archive"
    models.mkdir(), dest.mkdir()
    names = ["nav_macd.zip", "nav_macd.yaml", "nav_macd.stage1.yaml", "nav_macd.eval.json", "nav_macd_x.zip", "nav_macdx.zip"]
    for name in names:
        (models / name).write_text(name)
    assert pick.archive(models, "nav_macd", dest) == sorted(names[:4])
    assert sorted(p.name for p in dest.iterdir()) == sorted(names[:4])
    assert sorted(p.name for p in models.iterdir()) == ["nav_macd_x.zip", "nav_macdx.zip"]
    assert (dest / "nav_macd.stage1.yaml").read_text() == "nav_macd.stage1.yaml"


def test_pick_refuses_to_compare_with_a_model_of_another_task(tiny_config, tmp_path):
    sys.path.insert(0, str(CONFIG_DIR.parents[1] / "tools"))  # tools/pick.py
    import pick

    from sb3_macd.envs import task_settings
    from sb3_macd.runs import RunDir

    run = RunDir(tmp_path / "run")
    assert train_tiny(tiny_config, run.path) == 0
    assert pick._other_task(run.model_file, run) == ""
    shipped = CONFIG_DIR.parents[1] / "models" / "navigation_n6_macd.zip"
    assert pick._other_task(shipped, run) == "max_steps: 50, not 20, n_agents: 6, not 3"
    # the first design's slot counts shape the observation, not the task; a prey's policy is the task
    assert task_settings("navigation", {"n_agents": 6, "k_agents": 4, "k_landmarks": 4}) == task_settings(
        "navigation", {"n_agents": 6}
    )
    assert task_settings("predator_prey", {"prey_policy": "evade"}) != task_settings("predator_prey", {})
    command = [sys.executable, str(CONFIG_DIR.parents[1] / "tools" / "pick.py"), str(run.path), "navigation_n6_macd"]
    env = {**os.environ, "PYTHONPATH": str(CONFIG_DIR.parents[1])}
    result = subprocess.run(command, capture_output=True, text=True, timeout=120, env=env)
    assert result.returncode == 2 and result.stderr.count("\n") == 1, result.stderr
    assert "was trained on another task (max_steps: 50, not 20, n_agents: 6, not 3)" in result.stderr
    assert shipped.is_file()


def test_ship_names_the_task_settings_that_are_not_the_scenarios_defaults():
    sys.path.insert(0, str(CONFIG_DIR.parents[1] / "tools"))  # tools/ship.py
    import ship

    repo = CONFIG_DIR.parents[1]
    first_design = repo / "benchmarks/paper/table2/first_design/predator_prey_5v2_macd.zip"  # the default prey
    assert ship._task_note(first_design) == ""  # the team is the heading's
    assert ship._task_note(repo / "models" / "predator_prey_5v2_macd.zip") == ", prey_policy evade"


def test_keep_wip_keeps_a_runs_records_and_the_rules_checkpoints_without_its_logs(tiny_config, tmp_path):
    sys.path.insert(0, str(CONFIG_DIR.parents[1] / "tools"))  # tools/keep_wip.py
    import keep_wip

    from sb3_macd.runs import RunDir

    run = RunDir(tmp_path / "run")
    assert train_main(["--config", str(tiny_config), "--out", str(run.path), "--no-progress", "--timesteps", "700"]) == 0
    run.sweep_eval_file.write_text("{}")
    run.model_file.unlink()  # a run cut between checkpoints: its newest checkpoint is what continues it
    checkpoints = sorted(run.checkpoints(), key=lambda p: int(p.stem.split("_")[1]))
    assert len(checkpoints) > 4 and (run.path / "tb").is_dir()
    dest = tmp_path / "wip" / "run"
    (dest / "stale").mkdir(parents=True)
    keep_wip.keep(run, dest)
    assert not (dest / "tb").exists() and not (dest / "stale").exists()
    for name in ("run.json", "config.yaml", "training.json", "evaluations.jsonl", "best_model.zip", "sweep_eval.json"):
        assert (dest / name).read_bytes() == (run.path / name).read_bytes(), name
    kept = sorted(dest.joinpath("checkpoints").iterdir(), key=lambda p: int(p.stem.split("_")[1]))
    assert [p.name for p in kept] == [p.name for p in checkpoints[-4:]]  # the rule's candidates, the newest resumes
    assert model_candidates(dest)[1:] == [dest / "checkpoints" / p.name for p in checkpoints[-4:]]
    # kept for good once the models are shipped: the records, without a model or a checkpoint
    records = tmp_path / "records" / "run"
    keep_wip.keep(run, records, records_only=True)
    assert sorted(p.name for p in records.iterdir()) == sorted(
        ["run.json", "config.yaml", "training.json", "evaluations.jsonl", "best_model.json", "sweep_eval.json"]
    )


def test_refresh_chains_keeps_the_chains_it_finds_then_writes_then_checks_every_record_that_reads_them(tmp_path):
    sys.path.insert(0, str(CONFIG_DIR.parents[1] / "tools"))  # tools/refresh_chains.py
    import refresh_chains

    assert refresh_chains.commands(tmp_path) == []  # no chain on this machine: nothing to keep
    (tmp_path / "runs" / "sweeps" / "table1_current").mkdir(parents=True)
    (tmp_path / "models" / "wip" / "table1_current").mkdir(parents=True)  # under way: kept in models/wip
    steps = [command[1:] for command in refresh_chains.commands(tmp_path)]
    assert steps[0] == ["tools/keep_wip.py", "runs/sweeps/table1_current", "models/wip/table1_current"]
    assert steps[1] == ["studies/filter_drift.py", "--record", "runs/sweeps/table1_current"]  # only what it has
    written = [s[0] for s in steps if len(s) == 1]
    checked = [s[0] for s in steps if s[1:] == ["--check"]]
    assert set(refresh_chains.STUDIES) == set(written) and checked == ["studies/filter_drift.py", *written]
    assert steps.index([checked[0], "--check"]) > max(steps.index([w]) for w in written)  # checks after every write
    # a chain with a records folder: kept in models/wip while that folder is there, its section written and checked
    (tmp_path / "runs" / "sweeps" / "table2_current").mkdir(parents=True)
    (tmp_path / "models" / "wip" / "table2_current").mkdir(parents=True)
    records, script = refresh_chains.RECORDS["table2_current"]
    steps = [command[1:] for command in refresh_chains.commands(tmp_path)]
    assert ["tools/keep_wip.py", "runs/sweeps/table2_current", "models/wip/table2_current"] in steps
    assert steps.index([script, "--records-only"]) < steps.index([script, "--records-only", "--check"])
    # once it ended and models/wip/<name> was removed: its records alone, for good, where the section reads them
    (tmp_path / "models" / "wip" / "table2_current").rmdir()
    steps = [command[1:] for command in refresh_chains.commands(tmp_path)]
    assert ["tools/keep_wip.py", "runs/sweeps/table2_current", records, "--records-only"] in steps
    assert not any("models/wip/table2_current" in s for s in steps)
    # a chain whose records only STUDIES table: kept for good, with no section script of its own
    (tmp_path / "models" / "wip" / "table1_current").rmdir()
    steps = [command[1:] for command in refresh_chains.commands(tmp_path)]
    table1_records, table1_script = refresh_chains.RECORDS["table1_current"]
    assert table1_script is None and [s for s in steps if "--records-only" in s and "tools/keep_wip.py" in s] == [
        ["tools/keep_wip.py", "runs/sweeps/table1_current", table1_records, "--records-only"],
        ["tools/keep_wip.py", "runs/sweeps/table2_current", records, "--records-only"],
    ]
    # what it checks is what CI checks
    ci = (CONFIG_DIR.parents[1] / ".ci" / "run").read_text()
    assert all(f"python {' '.join(s[:-1])} --check" in ci for s in steps if s[-1] == "--check")


def test_evaluating_a_model_on_another_scenario_is_a_one_line_error(tiny_config, tmp_path):
    assert train_tiny(tiny_config, tmp_path / "run") == 0
    result = subprocess.run(
        [sys.executable, "evaluate.py", str(tmp_path / "run" / "model.zip"), "--env", "predator_prey"],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert result.returncode == 2 and len(result.stderr.strip().splitlines()) == 1
    assert "trained on navigation" in result.stderr


def test_success_bonus_is_added_only_on_successful_episode_ends():
    from sb3_macd import make_vec_env
    from sb3_macd.training import SuccessBonus

    venv = make_vec_env("navigation", 2, seed=0, n_agents=1)
    env = SuccessBonus(venv, 5.0)
    env.reset()
    world = venv.scenario.world
    world.pos[0, 0] = world.pos[0, 1]  # env 0: the agent sits on its landmark
    world.pos[1, 0] = world.pos[1, 1] + 0.5
    venv.scenario._geometry.clear()
    _, rewards, dones, infos = env.step(np.zeros((2, 1), dtype=int))
    assert dones[0] and infos[0]["success"] and not dones[1]
    assert rewards[0] == pytest.approx(5.0)  # bonus + minus a zero distance
    assert rewards[1] < 0


def test_coverage_bonus_credits_each_agent_whose_landmark_is_covered():
    from sb3_macd import make_vec_env
    from sb3_macd.buffers import per_agent_rewards
    from sb3_macd.training.shaping import shaped

    venv = make_vec_env("navigation", 1, seed=0, n_agents=2)
    env = shaped(venv, success_bonus=0.0, coverage_bonus=2.0)  # what training wraps
    env.reset()
    world = venv.scenario.world
    world.pos[0, 1] = world.pos[0, 2]  # agent 1 on landmark 0, agent 0 far from landmark 1
    world.pos[0, 0] = world.pos[0, 3] + 0.7
    venv.scenario._geometry.clear()
    _, rewards, _, infos = env.step(np.zeros((1, 2), dtype=int))
    matched = venv.scenario.matched_distances()[0]
    assert matched[1] < 0.1 < matched[0]
    assert rewards[0] == pytest.approx(-matched.mean() + 2.0 * 0.5, abs=1e-5)  # the team's: its mean
    # each agent's own credit, as MACDPPO reads it: the shared distance term plus its own bonus
    agents = per_agent_rewards(rewards, infos, 2)[0]
    assert agents == pytest.approx([-matched.mean(), -matched.mean() + 2.0], abs=1e-5)
    # the penalty: minus 3 to the agent whose landmark is not covered, nothing to the one on its landmark
    env = shaped(venv, success_bonus=0.0, coverage_bonus=0.0, uncovered_penalty=3.0)
    _, rewards, _, infos = env.step(np.zeros((1, 2), dtype=int))
    matched = venv.scenario.matched_distances()[0]
    assert matched[1] < 0.1 < matched[0]
    assert rewards[0] == pytest.approx(-matched.mean() - 3.0 * 0.5, abs=1e-5)
    assert per_agent_rewards(rewards, infos, 2)[0] == pytest.approx([-matched.mean() - 3.0, -matched.mean()], abs=1e-5)
    for name in ("coverage_bonus", "uncovered_penalty"):
        with pytest.raises(ValueError, match=f"{name} applies to navigation only"):
            TrainConfig(env="predator_prey", **{name: 1.0})


#: configs kept with results: the paper tables' models and the studies' records
RECORD_CONFIGS = [*(CONFIG_DIR.parents[1] / "benchmarks" / "paper").glob("*/*.yaml"),
                  *(CONFIG_DIR.parents[1] / "studies" / "records" / "width").glob("*.yaml")]  # fmt: skip


@pytest.mark.parametrize("path", sorted([*CONFIG_DIR.glob("*.yaml"), *RECORD_CONFIGS]), ids=lambda p: p.stem)
def test_every_shipped_config_loads_and_builds_its_model(path, tmp_path):
    config = load_config(path)
    env = make_vec_env(config.env, 2, seed=0, **config.env_kwargs)
    model = build_model(config, env, tmp_path)
    assert model.policy.comm_mode == METHODS[config.method]
    assert model.n_steps == config.algo_kwargs["n_steps"]


SHIPPED = sorted((CONFIG_DIR.parents[1] / "models").glob("*.zip"))


@pytest.mark.parametrize("path", SHIPPED, ids=lambda p: p.stem)
def test_every_shipped_model_loads_acts_and_has_its_companion_files(path):
    from sb3_macd import MACDPPO
    from sb3_macd.training import load_scenario_config

    for suffix in (".yaml", ".train.json", ".eval.json", ".evaluations.jsonl", ".best.json"):
        assert path.with_suffix(suffix).is_file(), f"{path.stem}{suffix} is missing"
    scenario = load_scenario_config(path)
    assert scenario["env"] == load_config(path.with_suffix(".yaml")).env
    env = make_vec_env(scenario["env"], 2, seed=0, **scenario["env_kwargs"])
    model = MACDPPO.load(path, env=env, device="cpu")
    actions, _ = model.predict(env.reset(), deterministic=True)
    assert actions.shape == (2, env.observation_space["obs"].shape[0])
    record = json.loads(path.with_suffix(".eval.json").read_text())[0]
    assert record["summary"]["episodes"] == 100


@pytest.mark.parametrize("path", SHIPPED, ids=lambda p: p.stem)
def test_every_shipped_model_evaluates_to_its_recorded_numbers(path):
    """The tables' episodes replayed with today's code: a refactor that changes what a model does shows here.

    Episode by episode, at least 90% end as recorded (the same success at the same step), and the summary stays
    within 3 points of success and 2% of steps. Not every episode: the last bits of floating point differ between
    CPUs, and where two actions or an edge's keep and drop are nearly tied that flips an episode (a new machine
    replayed 1 and 7 of the first-design 5v2 and 7v2 MACD-RL models' 100 episodes differently, every other
    model's exactly, as the machine that recorded them did)."""
    from sb3_macd.training import evaluate_saved_model

    record = json.loads(path.with_suffix(".eval.json").read_text())[0]
    result, _ = evaluate_saved_model(path, record["summary"]["episodes"], record["seed"], **record["env_kwargs"])
    recorded = list(zip(record["episodes"]["success"], record["episodes"]["steps"]))
    replayed = list(zip(result.success.tolist(), result.steps.tolist()))
    assert len(replayed) == len(recorded) == record["summary"]["episodes"]
    same = sum(a == b for a, b in zip(recorded, replayed))
    assert same >= 0.9 * len(recorded), f"{len(recorded) - same} of {len(recorded)} episodes end otherwise"
    summary, expected = result.summary(), record["summary"]
    assert summary["success_mean"] == pytest.approx(expected["success_mean"], abs=3.0)
    assert summary["steps_mean"] == pytest.approx(expected["steps_mean"], rel=0.02)


@pytest.mark.parametrize("scenario", sorted({p.stem.rsplit("_", 1)[0] for p in SHIPPED}))
def test_the_shipped_models_of_a_scenario_were_trained_with_one_recipe(scenario):
    """What tools/ship.py refuses, held for what is shipped: configs differ only in the method and its own settings,
    and the models are of one design."""
    from sb3_macd.fairness import recipe_differences
    from sb3_macd.serialization import model_design

    paths = [p for p in SHIPPED if p.stem.rsplit("_", 1)[0] == scenario]
    configs = {p.stem: yaml.safe_load(p.with_suffix(".yaml").read_text()) for p in paths}
    assert len(configs) >= 2
    first = next(iter(configs))
    assert {name: recipe_differences(configs[first], c) for name, c in configs.items()} == {name: [] for name in configs}
    assert len({model_design(p) for p in paths}) == 1


def test_resume_trains_with_the_configs_hyperparameters(tiny_config, tmp_path):
    from sb3_macd.training import train

    out = tmp_path / "run"
    assert train_tiny(tiny_config, out) == 0
    checkpoint = sorted((out / "checkpoints").glob("ckpt_*.zip"))[0]
    config = yaml.safe_load((out / "config.yaml").read_text())
    config["algo_kwargs"].update(n_epochs=2, batch_size=16, cd_kl_weight=0.5)
    config["policy_kwargs"]["detach_kl"] = True
    config["total_timesteps"] = 384
    train(config, out, resume=checkpoint, progress=False)
    resumed = MACDPPO.load(out / "model.zip")
    assert (resumed.n_epochs, resumed.batch_size, resumed.cd_kl_weight) == (2, 16, 0.5)
    assert resumed.policy_kwargs["detach_kl"] and resumed.policy_kwargs["hidden_dim"] == 16

    before = {p: p.read_bytes() for p in out.rglob("*") if p.is_file()}
    config["policy_kwargs"]["hidden_dim"] = 32  # another network: the checkpoint's weights cannot continue in it
    with pytest.raises(ValueError, match="weights do not fit the config's policy_kwargs"):
        train(config, out, resume=checkpoint, progress=False)
    config["policy_kwargs"]["hidden_dim"] = 16
    config["algo_kwargs"]["cd_kl_weight"] = -1.0
    with pytest.raises(ValueError, match="cd_kl_weight must be >= 0"):
        train(config, out, resume=checkpoint, progress=False)
    assert before == {p: p.read_bytes() for p in out.rglob("*") if p.is_file()}

    del config["algo_kwargs"]["cd_kl_weight"]  # left out of the config: the default, not the checkpoint's 0.5
    train(config, out, resume=checkpoint, progress=False)
    assert MACDPPO.load(out / "model.zip").cd_kl_weight == 1.0


def test_override_is_the_one_rule_for_flags_and_sweep_cells():
    base = load_config(CONFIG_DIR / "navigation_macd.yaml")
    assert base.curriculum == [3, 6]
    config = base.override({"algo_kwargs": {"n_epochs": 2}, "seed": 3}, team={"n_agents": 15})
    assert config.curriculum is None and config.env_kwargs["n_agents"] == 15  # a team size wins over it
    assert config.algo_kwargs["n_epochs"] == 2 and config.algo_kwargs["gamma"] == base.algo_kwargs["gamma"]
    assert base.override({"curriculum": [6, 15]}, team={"n_agents": 15}).curriculum == [6, 15]  # unless one is given
    assert base.override({"algo_kwargs.n_epochs": 3}).algo_kwargs == {**base.algo_kwargs, "n_epochs": 3}  # dotted
    assert base.curriculum == [3, 6] and base.env_kwargs["n_agents"] == 6  # the config itself is left alone
    with pytest.raises(ValueError, match="unknown setting 'n_epochs'"):
        base.override({"n_epochs": 2})
    with pytest.raises(ValueError, match="unknown setting 'seed.x'"):
        base.override({"seed.x": 2})


@pytest.mark.parametrize(
    "settings, message",
    [
        ({"n_envs": "4e6"}, "n_envs must be a whole number, got '4e6'"),
        ({"total_timesteps": 1.5}, "total_timesteps must be a whole number"),
        ({"eval_freq": 0}, "eval_freq must be >= 1"),
        ({"stop_success": True}, "stop_success must be a number"),
        ({"normalize_reward": "yes"}, "normalize_reward must be true or false"),
        ({"curriculum": [3, 0]}, "curriculum must list team sizes >= 1"),
        ({"curriculum": 6}, "curriculum must list team sizes >= 1"),
        ({"algo_kwargs": [1]}, "algo_kwargs must be a mapping"),
        ({"method": "mappo"}, "unknown method 'mappo'"),
        ({"env": "spread"}, "spread"),
        ({"epochs": 4}, "unknown settings \\['epochs'\\]"),
    ],
)
def test_a_config_is_typed_and_validated_when_it_is_made(settings, message, tmp_path):
    path = tmp_path / "bad.yaml"
    path.write_text(yaml.safe_dump(settings))
    with pytest.raises(ValueError, match=message):
        TrainConfig.from_yaml(path)


def test_a_config_round_trips_through_its_yaml_with_whole_numbers_as_int(tmp_path):
    config = TrainConfig.from_dict({"total_timesteps": 4.0e6, "curriculum": [3.0, 6], "max_minutes": 30})
    assert config.total_timesteps == 4_000_000 and isinstance(config.total_timesteps, int)
    assert config.curriculum == [3, 6] and config.max_minutes == 30.0
    path = tmp_path / "config.yaml"
    path.write_text(config.to_yaml())
    assert TrainConfig.from_yaml(path) == config
    assert "total_timesteps: 4000000" in path.read_text()


def _weights(path):
    return MACDPPO.load(path).policy.state_dict()


def test_a_warm_started_run_trains_with_its_own_seed(tiny_config, tmp_path):
    """Loading the source model must not reseed the run with the source's seed (SB3's load seeds every generator
    and the env it is given): the same seed gives the same run, another seed another run."""
    assert train_tiny(tiny_config, tmp_path / "source", "--timesteps", "128") == 0
    source = str(tmp_path / "source" / "model.zip")
    for name, seed in (("a", "1"), ("b", "1"), ("c", "2")):
        assert train_tiny(tiny_config, tmp_path / name, "--init-from", source, "--seed", seed, "--timesteps", "128") == 0
    a, b, c = (_weights(tmp_path / name / "model.zip") for name in "abc")
    assert all(np.array_equal(a[k], b[k]) for k in a)
    assert not all(np.array_equal(a[k], c[k]) for k in a)


def test_a_resumed_segment_does_not_replay_the_first_segments_episodes(tiny_config, tmp_path):
    from sb3_macd.training.run import prepare_run

    assert train_tiny(tiny_config, tmp_path / "run") == 0
    checkpoint = sorted((tmp_path / "run" / "checkpoints").glob("ckpt_*.zip"))[0]
    config = TrainConfig.from_yaml(tmp_path / "run" / "config.yaml")

    def first_observation(resume):
        run = prepare_run(config, tmp_path / "run", resume, None, "cpu", 0, False, overwrite=True)
        return run.model.get_env().reset()["obs"]

    fresh, resumed, again = first_observation(None), first_observation(checkpoint), first_observation(checkpoint)
    assert not np.allclose(fresh, resumed)  # the resumed segment's episodes are new ones...
    np.testing.assert_array_equal(resumed, again)  # ...and the same ones for every resume of that checkpoint


def test_tuned_model_is_the_shipped_configs_model_and_python_train_py_ends_by_itself():
    from sb3_macd.training import tuned_model

    config = load_config(CONFIG_DIR / "navigation_transfer.yaml")
    model = tuned_model("navigation", "transfer", n_agents=4)
    assert (model.n_envs, model.n_steps, model.batch_size, model.n_epochs) == (
        config.n_envs, config.algo_kwargs["n_steps"], config.algo_kwargs["batch_size"], config.algo_kwargs["n_epochs"]
    )  # fmt: skip
    assert model.policy_kwargs["comm"] == "range" and model.env.observation_space["obs"].shape[0] == 4
    assert model.get_vec_normalize_env() is not None  # the config's reward normalisation
    for method in ("macd", "transfer", "none"):  # the default configs stop at 95% validation success
        assert load_config(CONFIG_DIR / f"navigation_{method}.yaml").stop_success == 0.95


def test_a_new_method_is_one_record_and_one_config(tmp_path):
    """DESIGN's change table: a Method registered and a config naming it train, table and keep the fairness rule."""
    from sb3_macd import methods
    from sb3_macd.fairness import recipe_differences
    from sb3_macd.training import train

    toy = methods.register(methods.Method("toy", "a toy method", "full", algo_settings=frozenset({"toy_weight"})))
    try:
        config = write_run_config_like(tmp_path, method="toy")
        train(load_config(config), tmp_path / "run", progress=False)
        assert MACDPPO.load(tmp_path / "run" / "model.zip").policy_kwargs["comm"] == "full"
        assert methods.label("toy") == toy.label and "toy" in methods.COMM_BY_METHOD
        base = yaml.safe_load(config.read_text())
        transfer = {**base, "method": "transfer"}
        own = {**base, "algo_kwargs": {**base["algo_kwargs"], "toy_weight": 1.0}}
        assert recipe_differences(transfer, own) == []  # its own setting is not a difference of recipe
    finally:
        methods.unregister("toy")
    assert "toy" not in methods.REGISTRY and "toy_weight" not in methods.OWN_ALGO_SETTINGS
    with pytest.raises(ValueError, match="unknown method 'toy'"):
        TrainConfig(method="toy")


def write_run_config_like(folder, **changes):
    from conftest import write_run_config

    return write_run_config(folder, "toy.yaml", **changes)
