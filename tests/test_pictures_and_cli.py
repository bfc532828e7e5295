"""Pictures that show the method, and the command-line options rl-zoo3 users expect."""

import json

import numpy as np
import pytest
import yaml
from conftest import TINY_RUN as TINY
from conftest import write_run_config
from PIL import Image

from sb3_macd import MACDPPO, make_vec_env
from sb3_macd.cli import evaluate_main, train_main
from sb3_macd.envs import make_scenario
from sb3_macd.envs.render import _AGENT, _DROPPED, _KEPT, _SUCCESS, render_frame
from sb3_macd.visualize import episode, record_episode


@pytest.fixture
def tiny_config(tmp_path):
    return write_run_config(tmp_path, env_kwargs={"n_agents": 3, "max_steps": 12}, total_timesteps=128,
                            eval_episodes=2, checkpoint_freq=64)  # fmt: skip


def _px(scenario, p, size=480):
    half = 1.5 * scenario.arena_size
    scale = size / (2 * half)
    return int((p[0] + half) * scale), int((half - p[1]) * scale)


def test_agents_are_drawn_on_top_of_landmarks_and_edges_are_kept_bold_or_dropped_dashed():
    scenario = make_scenario("navigation", 1, seed=0, n_agents=2)
    scenario.reset()
    w = scenario.world
    w.pos[0, 0], w.pos[0, 1] = (-0.4, 0.0), (0.4, 0.0)  # in communication range of each other
    w.pos[0, 2] = w.pos[0, 0]  # a landmark under agent 0
    w.pos[0, 3] = (0.0, 0.9)
    frame = render_frame(scenario, 0, kept_edges=np.eye(2), show_detection=False)
    x, y = _px(scenario, w.pos[0, 0])
    assert tuple(frame[y + 4, x + 4]) == _AGENT  # beside the label, inside the agent's disc
    xs = range(_px(scenario, (-0.25, 0))[0], _px(scenario, (0.25, 0))[0])
    row = [tuple(frame[y, x]) for x in xs]
    assert _DROPPED in row and (255, 255, 255) in row  # dashed: grey with gaps
    kept = render_frame(scenario, 0, kept_edges=np.ones((2, 2)), show_detection=False, success=True, legend=True)
    assert all(tuple(kept[y, x]) == _KEPT for x in xs)  # bold and solid
    assert tuple(kept[10, 470]) == _SUCCESS and kept.shape[0] > kept.shape[1]  # banner, legend strip


def test_the_episode_includes_its_final_state_and_the_gif_holds_it(tmp_path):
    model = MACDPPO("MACDPolicy", make_vec_env("navigation", 1, n_agents=3, max_steps=6), seed=0)
    steps = list(episode(model, "navigation", {"n_agents": 3, "max_steps": 6}, seed=5))
    assert len(steps) == 7 and steps[-1].final and int(steps[-1].scenario.t[0]) == 6
    length = record_episode(model, "navigation", {"n_agents": 3, "max_steps": 6}, tmp_path / "e.gif", seed=5)
    assert length == 6
    gif = Image.open(tmp_path / "e.gif")
    durations = []
    for k in range(gif.n_frames):
        gif.seek(k)
        durations.append(gif.info["duration"])
    assert max(durations) >= 1000  # the final frame held


def test_mp4_and_stochastic_pictures(tmp_path):
    model = MACDPPO("MACDPolicy", make_vec_env("navigation", 1, n_agents=4, max_steps=8), seed=0)
    kwargs = {"n_agents": 4, "max_steps": 8}
    record_episode(model, "navigation", kwargs, tmp_path / "e.mp4", seed=1)
    assert (tmp_path / "e.mp4").stat().st_size > 1000
    edges = [[s.edges for s in episode(model, "navigation", kwargs, seed=1, deterministic=d)] for d in (True, True, False)]
    assert all(np.array_equal(a, b) for a, b in zip(edges[0], edges[1]))
    assert not all(np.array_equal(a, b) for a, b in zip(edges[0], edges[2]))  # --stochastic samples the edges


def test_train_flags_seeds_final_evaluation_model_card_and_plot(tiny_config, tmp_path, capsys):
    out = tmp_path / "runs"
    argv = ["--config", str(tiny_config), "--out", str(out), "--no-progress", "--seeds", "0", "1",
            "--eval-freq", "32", "--eval-episodes", "1", "--save-freq", "64", "--env-kwargs", "max_steps=9"]  # fmt: skip
    assert train_main(argv) == 0
    printed = capsys.readouterr().out
    assert "final evaluation" in printed and "success" in printed
    for seed in (0, 1):
        run = out / f"s{seed}"
        config = yaml.safe_load((run / "config.yaml").read_text())
        assert config["seed"] == seed and config["eval_freq"] == 32 and config["checkpoint_freq"] == 64
        assert config["eval_episodes"] == 1 and config["env_kwargs"]["max_steps"] == 9
        card = (run / "README.md").read_text()
        assert "MACD-RL" in card and "MACDPPO.load" in card and "| model |" in card
        assert json.loads((run / "training.json").read_text())["final_evaluation"]["episodes"] == 1
    plot = tmp_path / "curve.png"
    assert evaluate_main([str(out / "s0" / "model.zip"), str(out / "s1" / "model.zip"), "--episodes", "1",
                          "--plot", str(plot)]) == 0  # fmt: skip
    assert Image.open(plot).size[0] > 500


def test_an_unfinished_curriculum_is_said(tmp_path, capsys):
    config = {**TINY, "env_kwargs": {"max_steps": 5}, "curriculum": [2, 3]}
    path = tmp_path / "c.yaml"
    path.write_text(yaml.safe_dump(config))
    assert train_main(["--config", str(path), "--out", str(tmp_path / "run"), "--no-progress"]) == 0
    printed = capsys.readouterr().out
    assert "curriculum 2 -> 3" in printed and "curriculum stopped at team size 2" in printed
    assert "trained for that size" in (tmp_path / "run" / "README.md").read_text()


@pytest.mark.parametrize(
    "extra, message",
    [
        (["--env-kwargs", "max_steps"], "KEY=VALUE"),
        (["--env-kwargs", "n_agents=4"], "--n-agents"),
        (["--env-kwargs", "bogus=1"], "bogus"),
    ],
)
def test_bad_env_kwargs_are_one_line_errors(tiny_config, tmp_path, capsys, extra, message):
    with pytest.raises(SystemExit) as stop:
        train_main(["--config", str(tiny_config), "--out", str(tmp_path / "r"), *extra])
    assert stop.value.code == 2
    err = capsys.readouterr().err
    assert message in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "r").exists()


@pytest.mark.parametrize(
    "extra, message", [(["--render", "x.txt"], ".gif or .mp4"), (["--attention", "a.png", "--agent", "9"], "--agent")]
)
def test_output_errors_come_before_the_evaluation(tmp_path, capsys, extra, message):
    model = MACDPPO("MACDPolicy", make_vec_env("navigation", 1, n_agents=3), seed=0)
    model.scenario_config = {"env": "navigation", "env_kwargs": {"n_agents": 3}, "method": "macd", "stage": 0}
    model.save(tmp_path / "m.zip")
    with pytest.raises(SystemExit) as stop:
        evaluate_main(
            [
                str(tmp_path / "m.zip"),
                "--episodes",
                "1000000",
                *[str(tmp_path / a) if a.endswith((".txt", ".png")) else a for a in extra],
            ]
        )
    assert stop.value.code == 2 and message in capsys.readouterr().err
