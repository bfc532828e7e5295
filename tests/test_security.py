"""Loading a model runs no code from it unless the user opts in."""

import base64
import json
import pathlib
import zipfile

import cloudpickle
import pytest

from sb3_macd import MACDPPO, make_vec_env
from sb3_macd.cli import evaluate_main


class _Payload:
    """Unpickling this writes a marker file: the code a crafted zip would run."""

    def __init__(self, marker: pathlib.Path) -> None:
        self.marker = str(marker)

    def __reduce__(self):
        return (pathlib.Path(self.marker).write_text, ("executed",))


def _craft(tmp_path, module="sb3_macd.policies"):
    env = make_vec_env("navigation", 1, n_agents=3)
    model = MACDPPO("MACDPolicy", env, policy_kwargs=dict(hidden_dim=16, cognition_dim=4), seed=0)
    model.scenario_config = {"env": "navigation", "env_kwargs": {"n_agents": 3}, "method": "macd", "stage": 0}
    clean = tmp_path / "clean.zip"
    model.save(clean)
    marker = tmp_path / "executed.txt"
    evil = base64.b64encode(cloudpickle.dumps(_Payload(marker))).decode()
    crafted = tmp_path / "crafted.zip"
    with zipfile.ZipFile(clean) as src, zipfile.ZipFile(crafted, "w") as dst:
        for item in src.infolist():
            payload = src.read(item.filename)
            if item.filename == "data":
                data = json.loads(payload)
                for key in ("observation_space", "lr_schedule", "rollout_buffer_class"):
                    data[key][":serialized:"] = evil
                data["policy_class"]["__module__"] = module
                data["extra_object"] = {":type:": "<class 'object'>", ":serialized:": evil}
                payload = json.dumps(data).encode()
            dst.writestr(item, payload)
    return crafted, marker


def test_loading_and_evaluating_a_crafted_zip_runs_nothing(tmp_path):
    crafted, marker = _craft(tmp_path)
    model = MACDPPO.load(crafted)
    actions, _ = model.predict(make_vec_env("navigation", 2, n_agents=5).reset(), deterministic=True)
    assert actions.shape == (2, 5)
    assert evaluate_main([str(crafted), "--episodes", "2"]) == 0
    assert not marker.exists()
    with pytest.raises(ValueError):  # the opt-in really is SB3's unpickling: the payload runs (then SB3 fails)
        MACDPPO.load(crafted, trusted=True)
    assert marker.exists()


def test_a_foreign_policy_class_is_refused_unless_trusted(tmp_path):
    crafted, marker = _craft(tmp_path, module="evil.module")
    with pytest.raises(ValueError, match="trusted=True"):
        MACDPPO.load(crafted)
    assert not marker.exists()


@pytest.mark.parametrize("content", [b"", b"PK\x03\x04 truncated", b"not a zip at all"])
def test_a_broken_zip_is_a_one_line_error(tmp_path, capsys, content):
    path = tmp_path / "broken.zip"
    path.write_bytes(content)
    with pytest.raises(ValueError, match="not a readable SB3 model zip"):
        MACDPPO.load(path)
    with pytest.raises(SystemExit) as stop:
        evaluate_main([str(path)])
    assert stop.value.code == 2 and len(capsys.readouterr().err.strip().splitlines()) == 1


def test_a_truncated_real_zip_is_refused(tmp_path):
    crafted, _ = _craft(tmp_path)
    data = (tmp_path / "clean.zip").read_bytes()
    (tmp_path / "cut.zip").write_bytes(data[: len(data) // 2])
    with pytest.raises(ValueError, match="not a readable"):
        MACDPPO.load(tmp_path / "cut.zip")
