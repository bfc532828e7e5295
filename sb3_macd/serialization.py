"""Reading model zips without running code from them.

An SB3 zip stores its weights as ``.pth`` files (SB3 reads them with ``torch.load(weights_only=True)``) and
everything else in a JSON ``data`` file, where objects JSON cannot hold (spaces, the policy class, schedules,
buffers) are cloudpickled under ``":serialized:"``. Unpickling those runs whatever code the file's author put
there. Here every serialized entry is replaced before SB3 sees it (SB3's ``custom_objects``): the spaces are
rebuilt from the recorded scenario (or their readable description), the policy class is ours after checking
the name the file gives, schedules are constants, the rest is dropped (SB3 recreates it on ``learn``).
"""

from __future__ import annotations

import contextlib
import io
import json
import os
import pathlib
import re
import zipfile
from collections.abc import Iterator
from typing import Any

import numpy as np
from stable_baselines3.common.running_mean_std import RunningMeanStd
from stable_baselines3.common.utils import ConstantSchedule

from sb3_macd.buffers import EdgeNoiseRolloutBuffer
from sb3_macd.envs import SCENARIOS
from sb3_macd.envs.vec import joint_spaces, make_vec_env
from sb3_macd.policies import MACDPolicy

#: a model zip whose members unpack to more than this is refused before anything is read (a zip bomb)
MAX_UNPACKED_BYTES = 1 << 30
#: what reading a file that is not a model zip, or a damaged one, can raise
READ_ERRORS = (OSError, KeyError, ValueError, zipfile.BadZipFile, EOFError, NotImplementedError)


@contextlib.contextmanager
def _readable(path: Any) -> Iterator[None]:
    """Any failure to read ``path`` as a zip in the block, but a missing file, as one ``ValueError`` line."""
    try:
        yield
    except FileNotFoundError:
        raise
    except READ_ERRORS as error:
        raise ValueError(f"{path} is not a readable SB3 model zip ({type(error).__name__}: {error})") from None


def _open(path: str | os.PathLike | io.BufferedIOBase) -> zipfile.ZipFile:
    if isinstance(path, io.BufferedIOBase):
        path.seek(0)
        archive = zipfile.ZipFile(path)
    else:
        path = pathlib.Path(path)
        if path.suffix != ".zip" and not path.is_file() and path.with_suffix(".zip").is_file():
            path = path.with_suffix(".zip")  # SB3 accepts the name without .zip
        archive = zipfile.ZipFile(path)
    unpacked = sum(info.file_size for info in archive.infolist())
    if unpacked > MAX_UNPACKED_BYTES:
        archive.close()
        raise ValueError(f"its members unpack to {unpacked:,} bytes, over the {MAX_UNPACKED_BYTES:,} a model may hold")
    return archive


def read_data(path: str | os.PathLike | io.BufferedIOBase) -> dict[str, Any]:
    """The zip's ``data`` as plain JSON (serialized entries stay as their JSON description, never unpickled).

    :raises ValueError: when ``path`` is not a readable SB3 model zip
    """
    try:
        with _readable(path), _open(path) as archive:
            data = json.loads(archive.read("data"))
            archive.getinfo("policy.pth")
    finally:
        if isinstance(path, io.BufferedIOBase):
            path.seek(0)
    if not isinstance(data, dict):
        raise ValueError(f"{path}: its data entry is not a JSON object")
    _record_legacy_slots(data)
    return data


def model_design(path: str | os.PathLike | io.BufferedIOBase) -> str:
    """``"current"`` for a model of the current design (it records its observation layout: every entity within
    detection range, a value per agent), ``"first"`` for one of the first design (4 slots, one team value; its
    layout is absent, or None where a later version of the code resumed it)."""
    policy_kwargs = read_data(path).get("policy_kwargs")
    return "current" if isinstance(policy_kwargs, dict) and policy_kwargs.get("obs_layout") else "first"


def _record_legacy_slots(data: dict[str, Any]) -> None:
    """Models of the first design record no ``obs_layout``: they were trained with that design's few observation
    slots (4 agents and 4 landmarks, ...), which their scenario record then names, so that they still run."""

    policy_kwargs, scenario = data.get("policy_kwargs"), data.get("scenario_config")
    if not isinstance(policy_kwargs, dict) or "obs_layout" in policy_kwargs or not isinstance(scenario, dict):
        return
    cls = SCENARIOS.get(scenario.get("env"))
    if cls is not None and isinstance(scenario.get("env_kwargs", {}), dict):
        scenario["env_kwargs"] = {**cls.legacy_slots, **scenario.get("env_kwargs", {})}


def read_extra(path: str | os.PathLike, name: str) -> dict[str, Any] | None:
    """A JSON file carried in the zip beside the model (``sb3_macd.runs.NORMALIZER`` / ``RUN_STATE``), or None.

    :raises ValueError: when ``path`` is not a readable zip, or ``name`` in it is not a JSON object
    """
    with _readable(path), _open(path) as archive:
        if name not in archive.namelist():
            return None
        value = json.loads(archive.read(name))
    if not isinstance(value, dict):
        raise ValueError(f"{path}: its {name} is not a JSON object")
    return value


def add_extras(zip_bytes: bytes, extras: dict[str, dict[str, Any]]) -> bytes:
    """Append JSON files to an in-memory SB3 zip (SB3 ignores files that are not ``.pth``)."""
    buffer = io.BytesIO(zip_bytes)
    with zipfile.ZipFile(buffer, "a", compression=zipfile.ZIP_DEFLATED) as archive:
        for name, payload in extras.items():
            archive.writestr(name, json.dumps(payload))
    return buffer.getvalue()


def is_serialized(value: Any) -> bool:
    return isinstance(value, dict) and ":serialized:" in value


def _spaces_from_description(data: dict[str, Any]) -> tuple[Any, Any] | None:
    """``(N, D)`` and the action count read from the spaces' readable description, e.g. ``Box(-inf, inf, (6, 36))``."""

    obs, act = data.get("observation_space"), data.get("action_space")
    if not (isinstance(obs, dict) and isinstance(act, dict)):
        return None
    match = re.search(r"'obs': Box\([^()]*\((\d+), (\d+)\)", str(obs.get("spaces", "")))
    nvec = re.findall(r"\d+", str(act.get("nvec", "")))
    if not match or not nvec or len(set(nvec)) != 1 or len(nvec) != int(match.group(1)):
        return None
    return joint_spaces(int(match.group(1)), int(match.group(2)), int(nvec[0]))


def _constant_schedule(description: Any, default: float) -> Any:
    match = re.search(r"ConstantSchedule\(val=([-+0-9.eE]+)\)", json.dumps(description))
    return ConstantSchedule(float(match.group(1)) if match else default)


def safe_custom_objects(
    path: str | os.PathLike | io.BufferedIOBase, env: Any = None, data: dict[str, Any] | None = None
) -> dict[str, Any]:
    """``custom_objects`` for SB3's ``load`` that leave nothing of ``path`` to unpickle.

    :param env: the env the model will run in; its spaces are used when the file records no scenario
    :param data: the zip's :func:`read_data`, when the caller has read it already
    :raises ValueError: for a policy class that is not MACDPolicy, or spaces that cannot be rebuilt
    """

    data = read_data(path) if data is None else data
    policy = data.get("policy_class")
    module = policy.get("__module__") if isinstance(policy, dict) else None
    if module != "sb3_macd.policies":
        raise ValueError(
            f"{path}: its policy class comes from module {module!r}, not sb3_macd.policies; if you trust the file, "
            "load it with trusted=True (evaluate.py/train.py: --trust-model)"
        )
    # The spaces the model was trained with: its readable description, else its recorded scenario, else env's.
    spaces = _spaces_from_description(data)
    if spaces is None and isinstance(data.get("scenario_config"), dict):
        scenario = data["scenario_config"]
        probe = make_vec_env(scenario["env"], 1, **scenario.get("env_kwargs", {}))
        spaces = (probe.observation_space, probe.action_space)
    if spaces is None and env is not None:
        spaces = (env.observation_space, env.action_space)
    if spaces is None:
        raise ValueError(f"{path} records no scenario and no readable spaces: pass env=, or trusted=True")
    objects: dict[str, Any] = {key: None for key, value in data.items() if is_serialized(value)}
    objects.update(policy_class=MACDPolicy, observation_space=spaces[0], action_space=spaces[1])
    if "rollout_buffer_class" in objects:
        objects["rollout_buffer_class"] = EdgeNoiseRolloutBuffer
    for key, default in (("learning_rate", 0.0), ("lr_schedule", 0.0), ("clip_range", 0.2)):
        if key in objects:
            objects[key] = _constant_schedule(data[key], default)
    if "clip_range_vf" in objects:
        objects["clip_range_vf"] = None
    return objects


# -- the reward normaliser, as plain JSON ------------------------------------------------------


def normalizer_path(model_path: str | os.PathLike) -> pathlib.Path:
    """Where the reward normaliser's statistics of a saved model live: ``<model>.normalizer.json``."""
    path = pathlib.Path(model_path)
    return path.with_name(path.stem + ".normalizer.json")


def normalizer_state(normalizer: Any) -> dict[str, Any]:
    """The reward normaliser as plain JSON (no pickle): running return statistics and its settings."""
    rms = normalizer.ret_rms
    return {
        "format": "sb3_macd.normalizer/1",
        "ret_rms": {"mean": float(np.asarray(rms.mean)), "var": float(np.asarray(rms.var)), "count": float(rms.count)},
        "gamma": float(normalizer.gamma),
        "epsilon": float(normalizer.epsilon),
        "clip_reward": float(normalizer.clip_reward),
    }


def normalizer_from_state(state: dict[str, Any], source: str = "normaliser") -> Any:
    """A ``RunningMeanStd`` of the return from :func:`normalizer_state`'s dict; ``ValueError`` if malformed."""

    try:
        stats = state["ret_rms"]
        rms = RunningMeanStd(shape=())
        rms.mean, rms.var, rms.count = np.float64(stats["mean"]), np.float64(stats["var"]), float(stats["count"])
    except (KeyError, TypeError, ValueError) as error:
        raise ValueError(f"{source} is not a normaliser written by train.py ({error})") from None
    if not (np.isfinite(rms.mean) and np.isfinite(rms.var) and rms.var >= 0 and rms.count > 0):
        raise ValueError(f"{source}: normaliser statistics out of range ({stats})")
    return rms


def read_normalizer(path: str | os.PathLike) -> Any:
    """A ``RunningMeanStd`` of the return from a normaliser JSON file; ``ValueError`` if malformed."""
    try:
        state = json.loads(pathlib.Path(path).read_text())
    except (OSError, ValueError) as error:
        raise ValueError(f"{path} is not a normaliser file written by train.py ({error})") from None
    return normalizer_from_state(state, str(path))
