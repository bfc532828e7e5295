"""The rl-zoo3 route: train with rl-zoo3's command line, enjoy a shipped model."""

import pathlib
import subprocess
import sys

import pytest

pytest.importorskip("rl_zoo3")
ROOT = pathlib.Path(__file__).resolve().parent.parent


def zoo(*args, cwd):
    result = subprocess.run(
        [sys.executable, "-m", "sb3_macd.zoo", *args], cwd=cwd, capture_output=True, text=True, timeout=600
    )
    assert result.returncode == 0, result.stderr[-2000:]
    return result.stdout


def test_rl_zoo3_trains_macdppo_and_enjoys_it(tmp_path):
    zoo("train", "--algo", "macdppo", "--env", "sb3_macd/Navigation-v0", "--env-kwargs", "n_agents:3", "-n", "256",
        "-f", str(tmp_path), "--num-threads", "1", "--eval-freq", "-1",
        "-params", "n_envs:2", "n_steps:32", "batch_size:64", "n_epochs:1", cwd=tmp_path)  # fmt: skip
    saved = tmp_path / "macdppo" / "sb3_macd-Navigation-v0_1" / "sb3_macd-Navigation-v0.zip"
    assert saved.is_file()
    out = zoo("enjoy", "--algo", "macdppo", "--env", "sb3_macd/Navigation-v0", "-f", str(tmp_path),
              "--env-kwargs", "n_agents:3", "--no-render", "-n", "60", cwd=tmp_path)  # fmt: skip
    assert "Mean episode length" in out


def test_rl_zoo3_enjoys_a_shipped_model(tmp_path):
    out = zoo("enjoy", "--algo", "macdppo", "--env", "sb3_macd/Navigation-v0",
              "--model", str(ROOT / "models" / "navigation_n6_transfer.zip"), "--env-kwargs", "n_agents:6",
              "--no-render", "-n", "200", "--deterministic", cwd=tmp_path)  # fmt: skip
    assert "Success rate" in out
