import os

import pytest
import torch
import yaml

# Two cores, often two pytest-xdist workers: one torch thread each keeps them from fighting.
torch.set_num_threads(int(os.environ.get("SB3_MACD_TEST_THREADS", "1")))

#: a train.py config that trains in seconds: navigation N=3, tiny networks, frequent evaluations and checkpoints
TINY_RUN = {
    "env": "navigation",
    "env_kwargs": {"n_agents": 3, "max_steps": 20},
    "method": "macd",
    "n_envs": 4,
    "total_timesteps": 256,
    "policy_kwargs": {"hidden_dim": 16, "cognition_dim": 4, "n_heads": 2, "n_hops": 1},
    "algo_kwargs": {"n_steps": 16, "batch_size": 32, "n_epochs": 1, "learning_rate": "lin_1e-3"},
    "eval_freq": 64,
    "eval_episodes": 3,
    "checkpoint_freq": 128,
    "torch_threads": 1,
}


def write_run_config(folder, name="tiny.yaml", **changes):
    """TINY_RUN with ``changes`` as a YAML file in ``folder``."""
    path = folder / name
    path.write_text(yaml.safe_dump({**TINY_RUN, **changes}))
    return path


@pytest.fixture
def tiny_config(tmp_path):
    return write_run_config(tmp_path)


@pytest.fixture
def tmp_model_path(tmp_path):
    return tmp_path / "model.zip"
