"""Every way a model file comes in (evaluate.py, --init-from, --resume, MACDPPO.load) meets damaged or hostile
zips with one line that says what is wrong, before any work, and runs nothing from them."""

import base64
import json
import zipfile

import cloudpickle
import pytest
from conftest import write_run_config

from sb3_macd import MACDPPO, serialization
from sb3_macd.cli import evaluate_main, train_main


class _Payload:
    def __init__(self, marker):
        self.marker = str(marker)

    def __reduce__(self):
        import pathlib

        return (pathlib.Path(self.marker).write_text, ("executed",))


@pytest.fixture(scope="module")
def trained(tmp_path_factory):
    folder = tmp_path_factory.mktemp("trained")
    config = write_run_config(folder, checkpoint_freq=64, eval_episodes=2, total_timesteps=128)
    assert train_main(["--config", str(config), "--out", str(folder / "run"), "--no-progress"]) == 0
    return folder / "run"


def _rewrite(source, target, change):
    """A copy of ``source`` with ``change(name, payload) -> [(name, payload), ...]`` applied to each member."""
    with zipfile.ZipFile(source) as src, zipfile.ZipFile(target, "w", zipfile.ZIP_DEFLATED) as dst:
        for item in src.infolist():
            for name, payload in change(item.filename, src.read(item.filename)):
                dst.writestr(name, payload)
    return target


def damaged_files(run, folder, marker):
    model = run / "checkpoints" / "ckpt_128.zip"
    raw = model.read_bytes()
    evil = base64.b64encode(cloudpickle.dumps(_Payload(marker))).decode()

    def crafted(name, payload):
        if name == "data":
            data = json.loads(payload)
            data["policy_class"][":serialized:"] = evil
            data["observation_space"][":serialized:"] = evil
            payload = json.dumps(data).encode()
        return [(name, payload)]

    files = {
        "empty": b"",
        "text": b"not a zip at all\n",
        "truncated": raw[: len(raw) // 2],
        "random": bytes(range(256)) * 64,
    }
    for name, content in files.items():
        (folder / f"{name}.zip").write_bytes(content)
    _rewrite(model, folder / "no_data.zip", lambda n, p: [] if n == "data" else [(n, p)])
    _rewrite(model, folder / "no_policy.zip", lambda n, p: [] if n == "policy.pth" else [(n, p)])
    _rewrite(model, folder / "bad_json.zip", lambda n, p: [(n, b"{not json" if n == "data" else p)])
    _rewrite(model, folder / "bad_run_state.zip", lambda n, p: [(n, b"[1, 2]" if n.endswith("run_state.json") else p)])
    _rewrite(model, folder / "extra_member.zip", lambda n, p: [(n, p)] + ([("extra.bin", b"\0" * 10)] if n == "data" else []))
    _rewrite(model, folder / "crafted.zip", crafted)
    # a zip bomb: a member that unpacks past the limit (compressed to almost nothing)
    with zipfile.ZipFile(folder / "bomb.zip", "w", zipfile.ZIP_DEFLATED) as bomb:
        with bomb.open("data", "w", force_zip64=True) as member:
            chunk = b"\0" * (1 << 22)
            for _ in range(serialization.MAX_UNPACKED_BYTES // len(chunk) + 1):
                member.write(chunk)
    return sorted(folder.glob("*.zip"))


#: files a model loads from: an extra member is ignored, the crafted entries are replaced (nothing runs), the run
#: state is read by --resume alone, which refuses a bad one
LOADABLE = ("extra_member", "crafted", "bad_run_state")


def _one_line_error(entry, argv, capsys):
    with pytest.raises(SystemExit) as stop:
        entry(argv)
    err = capsys.readouterr().err.strip()
    assert stop.value.code == 2, err
    assert len(err.splitlines()) == 1, err
    return err


def test_every_entry_point_refuses_a_damaged_or_hostile_model_in_one_line(trained, tmp_path, capsys, monkeypatch):
    monkeypatch.setattr(serialization, "MAX_UNPACKED_BYTES", 32 << 20)  # the bomb past it, in a fraction of a second
    marker = tmp_path / "executed.txt"
    bad_folder = tmp_path / "bad"
    bad_folder.mkdir()
    for bad in damaged_files(trained, bad_folder, marker):
        # --resume reads the file where a run keeps it: a copy in the run folder's checkpoints
        before = {p: p.stat().st_mtime for p in trained.rglob("*") if p.is_file()}
        resumable = trained / "checkpoints" / f"zz_{bad.name}"
        resumable.write_bytes(bad.read_bytes())
        new_run = str(tmp_path / "new")
        for entry, argv in (
            (evaluate_main, [str(bad), "--episodes", "1"]),
            (train_main, ["--init-from", str(bad), "--out", new_run, "--no-progress"]),
            (train_main, ["--resume", str(resumable), "--no-progress"]),
        ):
            if bad.stem in LOADABLE and not (bad.stem == "bad_run_state" and argv[0] == "--resume"):
                continue
            err = _one_line_error(entry, argv, capsys)
            assert "Traceback" not in err, (bad.name, argv, err)
        if bad.stem not in LOADABLE:
            with pytest.raises(ValueError):
                MACDPPO.load(bad)
        resumable.unlink()
        assert {p: p.stat().st_mtime for p in trained.rglob("*") if p.is_file()} == before, bad.name
        assert not (tmp_path / "new").exists()
    assert MACDPPO.load(bad_folder / "crafted.zip").policy is not None
    assert evaluate_main([str(bad_folder / "crafted.zip"), "--episodes", "1"]) == 0
    assert not marker.exists()
