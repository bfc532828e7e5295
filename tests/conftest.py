import os

import pytest
import torch

# Two cores, often two pytest-xdist workers: one torch thread each keeps them from fighting.
torch.set_num_threads(int(os.environ.get("SB3_MACD_TEST_THREADS", "1")))


@pytest.fixture
def tmp_model_path(tmp_path):
    return tmp_path / "model.zip"
