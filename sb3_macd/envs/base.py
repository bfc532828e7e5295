"""What every scenario shares: batched state, seeding, range-limited observations, episode book-keeping."""

from __future__ import annotations

import inspect
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any, ClassVar

import numpy as np

from sb3_macd.envs.world import N_ACTIONS, BatchedWorld, pairwise_distance

#: Observation slots per entity kind by default: every entity within detection range is seen while a kind has
#: at most this many members (navigation N <= 32; the paper's largest team is 29).
ALL_IN_RANGE = 32


@dataclass(frozen=True)
class ObsLayout:
    """How one agent's observation vector is laid out, so that a network can read it as a set of entities.

    ``own`` features first, then for each kind ``(name, width, slots)``: ``slots`` entities of ``width``
    features each, nearest first, the last feature a visibility flag (1 real, 0 padding; padding comes last).
    """

    own: int
    kinds: tuple[tuple[str, int, int], ...]

    @property
    def width(self) -> int:
        return self.own + sum(width * slots for _, width, slots in self.kinds)

    def to_json(self) -> dict[str, Any]:
        return {"own": self.own, "kinds": [list(kind) for kind in self.kinds]}

    @classmethod
    def from_json(cls, data: dict[str, Any]) -> ObsLayout:
        try:
            return cls(int(data["own"]), tuple((str(n), int(w), int(k)) for n, w, k in data["kinds"]))
        except (KeyError, TypeError, ValueError):
            raise ValueError(
                f"obs_layout must be {{'own': int, 'kinds': [[name, width, slots], ...]}}, got {data!r}"
            ) from None


@dataclass
class StepResult:
    """Everything one batched step returns (``B`` envs, ``N`` learning agents)."""

    obs: np.ndarray  #: (B, N, D) float32
    comm: np.ndarray  #: (B, N, N) float32, 1 where two agents can communicate
    rewards: np.ndarray  #: (B, N) per-agent rewards
    terminated: np.ndarray  #: (B,) bool, success
    truncated: np.ndarray  #: (B,) bool, time limit reached without success
    infos: list[dict[str, Any]] = field(default_factory=list)


def nearest_visible(
    delta: tuple[np.ndarray, np.ndarray],
    dist: np.ndarray,
    visible: np.ndarray,
    k: int,
    vel: np.ndarray | None = None,
    own_vel: np.ndarray | None = None,
) -> np.ndarray:
    """The ``k`` nearest visible entities of one kind, closest first, zero-padded.

    Each slot holds the relative position, the relative velocity when ``vel`` is given,
    and a visibility flag (1 for a real entity, 0 for padding).

    :param delta: x and y offsets to the entities, each of shape ``(B, n, m)``
    :param dist: distances, shape ``(B, n, m)``
    :param visible: which entities each observer sees, shape ``(B, n, m)``
    :param k: number of slots
    :param vel: the entities' velocities, shape ``(B, m, 2)``
    :param own_vel: the observers' velocities, shape ``(B, n, 2)`` (needed with ``vel``)
    :return: features, shape ``(B, n, k * (3 or 5))``
    """
    bsz, n, m = dist.shape
    width = 3 if vel is None else 5
    take = min(k, m)
    if take == 0:
        return np.zeros((bsz, n, k * width), dtype=np.float32)
    keyed = np.where(visible, dist, np.inf)
    # numpy's default sort (vectorised) is several times faster than a stable one here; only the unseen
    # entities tie (at inf), and their slots are zeros in any order
    if take < m:
        order = np.argpartition(keyed, take - 1, axis=-1)[..., :take]
        order = np.take_along_axis(order, np.argsort(np.take_along_axis(keyed, order, -1), axis=-1), -1)
    else:
        order = np.argsort(keyed, axis=-1)
    # Every feature of every entity in one array, zero where unseen, then one gather of whole slots: a gather
    # per feature and strided writes into the slots cost twice as much at N = 29.
    features = np.empty((bsz, n, m, width), dtype=np.float32)
    features[..., 0] = delta[0]
    features[..., 1] = delta[1]
    if vel is not None:
        for axis in (0, 1):
            features[..., 2 + axis] = vel[:, None, :, axis] - own_vel[:, :, None, axis]
    features[..., width - 1] = 1.0
    features *= visible[..., None]
    rows = (np.arange(bsz * n).reshape(bsz, n, 1) * m + order).ravel()
    slots = features.reshape(-1, width).take(rows, axis=0).reshape(bsz, n, take, width)
    if take < k:
        slots = np.concatenate([slots, np.zeros((bsz, n, k - take, width), dtype=np.float32)], axis=2)
    return slots.reshape(bsz, n, k * width)


class Scenario:
    """Base class of the batched scenarios: ``n_envs`` teams of ``n_agents`` learning agents.

    Subclasses define the entities (``_make_world``), spawning (``_spawn``), scripted entities
    (``_scripted_control``), observations (``_observe``) and rewards (``_reward_and_success``).

    :param n_envs: number of independent episodes stepped together
    :param detection_range: an agent observes entities within this distance
    :param comm_range: two agents can communicate within this distance
    :param max_steps: time limit; reaching it without success truncates the episode
    :param arena_size: entities spawn in ``[-arena_size, arena_size]^2``
    :param seed: seed of env 0; env ``b`` uses ``seed + b``
    """

    name: ClassVar[str] = ""
    agent_prefix: ClassVar[str] = "agent"
    #: the constructor argument that sets the learning team's size (what --n-agents, --curriculum and cross-N change)
    team_key: ClassVar[str] = "n_agents"
    #: the slot counts of the first design (4 agents, 4 landmarks, ...), which its saved models were trained with
    legacy_slots: ClassVar[dict[str, int]] = {}
    #: the paper's table of this scenario
    table_title: ClassVar[str] = ""
    #: what a team (``parse_team``) looks like, for error messages
    team_format: ClassVar[str] = "a team size N >= 1"

    def __init__(
        self,
        n_envs: int = 1,
        detection_range: float = 1.0,
        comm_range: float = 1.5,
        max_steps: int = 50,
        arena_size: float = 1.0,
        seed: int | None = None,
    ) -> None:
        if int(n_envs) < 1:
            raise ValueError(f"n_envs must be >= 1, got {n_envs}")
        for key, value in (("detection_range", detection_range), ("comm_range", comm_range), ("arena_size", arena_size)):
            if not value > 0:
                raise ValueError(f"{key} must be > 0, got {value}")
        if int(max_steps) < 1:
            raise ValueError(f"max_steps must be >= 1, got {max_steps}")
        self.n_envs = int(n_envs)
        self.detection_range = float(detection_range)
        self.comm_range = float(comm_range)
        self.max_steps = int(max_steps)
        self.arena_size = float(arena_size)
        self.world: BatchedWorld = self._make_world()
        self.agent_index = np.arange(self.n_agents)
        self.t = np.zeros(self.n_envs, dtype=np.int64)
        self.episode_rewards = np.zeros((self.n_envs, self.n_agents))
        self.rngs: list[np.random.Generator] = []
        self._geometry: dict[tuple[int, int, int, int], tuple] = {}
        self.seed(seed)

    @classmethod
    def team_size(cls, env_kwargs: dict[str, Any]) -> int:
        """The learning team's size that ``env_kwargs`` make (the default where they do not say)."""
        return int(env_kwargs.get(cls.team_key, cls.default(cls.team_key)))

    @classmethod
    def team_label(cls, env_kwargs: dict[str, Any]) -> str:
        """The team as tables and run names write it: ``"6"`` (navigation), ``"5v2"`` (predator-prey)."""
        return str(cls.team_size(env_kwargs))

    @classmethod
    def parse_team(cls, team: Any) -> dict[str, int]:
        """A team as sweeps write it (``6``, ``"5v2"``) -> the scenario arguments that make it; ``ValueError``
        when it is not :attr:`team_format`."""
        if isinstance(team, bool) or not isinstance(team, (int, str)) or not str(team).isdigit() or int(team) < 1:
            raise ValueError(f"team {team!r} is not {cls.team_format}")
        return {cls.team_key: int(team)}

    @classmethod
    def team_order(cls, label: str) -> tuple[int, ...]:
        """Sort key of team labels: smaller teams first."""
        return tuple(int(x) for x in label.split("v"))

    @classmethod
    def default(cls, key: str) -> Any:
        """The default of constructor argument ``key`` (e.g. ``Navigation.default("n_agents")`` is 6)."""
        return inspect.signature(cls.__init__).parameters[key].default

    # -- to be defined by scenarios --------------------------------------------------------------
    n_agents: int
    obs_layout: ObsLayout

    @property
    def obs_dim(self) -> int:
        return self.obs_layout.width

    def _make_world(self) -> BatchedWorld:
        raise NotImplementedError

    def _spawn(self, b: int, rng: np.random.Generator) -> None:
        """Place every entity of env ``b`` for a new episode."""
        raise NotImplementedError

    def _scripted_control(self) -> np.ndarray | None:
        """Control force on scripted entities, shape ``(B, E, 2)``, or ``None``."""
        return None

    def _observe(self, envs: np.ndarray | None) -> np.ndarray:
        """Observations of the agents of ``envs`` (``None``: all), shape ``(len(envs), N, D)``."""
        raise NotImplementedError

    def _reward_and_success(self) -> tuple[np.ndarray, np.ndarray, dict[str, np.ndarray]]:
        """Per-agent rewards (B, N), success (B,) and extra per-env episode info after a step."""
        raise NotImplementedError

    # -- shared machinery ------------------------------------------------------------------------
    def offsets(self, envs: np.ndarray | None, first: slice, second: slice) -> tuple:
        """``pairwise_distance`` between two entity ranges, memoised over all envs until the world moves.

        Observations, communication and rewards of one step look at the same pairs; computing them once
        halves the cost of a step at large N.
        """
        pos = self.world.pos
        if envs is not None:
            return pairwise_distance(pos[envs, first], pos[envs, second])
        key = (first.start or 0, first.stop or -1, second.start or 0, second.stop or -1)
        if key not in self._geometry:
            self._geometry[key] = pairwise_distance(pos[:, first], pos[:, second])
        return self._geometry[key]

    @property
    def agent_names(self) -> list[str]:
        return [f"{self.agent_prefix}_{i}" for i in range(self.n_agents)]

    def seed(self, seed: int | Sequence[int | None] | None = None) -> None:
        """Reseed every env: an int seeds env ``b`` with ``seed + b``; a sequence gives one seed per env."""
        if seed is None or isinstance(seed, (int, np.integer)):
            seeds = [None if seed is None else int(seed) + b for b in range(self.n_envs)]
        else:
            seeds = list(seed)
            if len(seeds) != self.n_envs:
                raise ValueError(f"expected {self.n_envs} seeds, one per env, got {len(seeds)}")
        self.rngs = [np.random.default_rng(s) for s in seeds]

    def reset(self, envs: np.ndarray | Sequence[int] | None = None) -> np.ndarray:
        """Start new episodes in ``envs`` (all by default) and return their observations."""
        envs = np.arange(self.n_envs) if envs is None else np.asarray(envs, dtype=np.int64)
        self._geometry.clear()
        for b in envs:
            self.world.vel[b] = 0.0
            self.world.active[b] = True
            self._spawn(int(b), self.rngs[b])
        self.t[envs] = 0
        self.episode_rewards[envs] = 0.0
        return self._observe(None if len(envs) == self.n_envs else envs)

    def observe(self, envs: np.ndarray | None = None) -> np.ndarray:
        """Observations of the agents of ``envs`` (all by default), shape ``(len(envs), N, D)``."""
        return self._observe(None if envs is None else np.asarray(envs))

    def communication(self, envs: np.ndarray | None = None) -> np.ndarray:
        """``comm[b, i, j] = 1`` iff agents i != j of env b are within ``comm_range``, shape ``(B, N, N)``."""
        agents = slice(0, self.n_agents)
        _, dist = self.offsets(envs, agents, agents)
        comm = (dist <= self.comm_range).astype(np.float32)
        comm[:, self.agent_index, self.agent_index] = 0.0
        return comm

    def check_actions(self, actions: np.ndarray) -> np.ndarray:
        """Validate a batch of actions, shape ``(B, N)`` of integers in ``0..4``; no silent clipping."""
        arr = np.asarray(actions)
        if arr.shape != (self.n_envs, self.n_agents):
            raise ValueError(f"expected actions of shape ({self.n_envs}, {self.n_agents}) (n_envs, n_agents), got {arr.shape}")
        if not np.issubdtype(arr.dtype, np.integer):
            if not np.all(np.mod(arr, 1) == 0):
                raise ValueError(f"actions must be integers in 0..{N_ACTIONS - 1}, got {arr}")
            arr = arr.astype(np.int64)
        if arr.min(initial=0) < 0 or arr.max(initial=0) >= N_ACTIONS:
            raise ValueError(f"actions must be integers in 0..{N_ACTIONS - 1}, got values {np.unique(arr)}")
        return arr

    def step(self, actions: np.ndarray) -> StepResult:
        """Apply one joint action per env and advance all envs; does not reset finished envs."""
        actions = self.check_actions(actions)
        control = np.zeros_like(self.world.pos)
        scripted = self._scripted_control()
        if scripted is not None:
            control += scripted
        control[:, : self.n_agents] += BatchedWorld.control_force(actions, self.world.accel[: self.n_agents])
        self.world.step(control)
        self._geometry.clear()
        self.t += 1
        rewards, success, extra = self._reward_and_success()
        self.episode_rewards += rewards
        terminated = success
        truncated = (self.t >= self.max_steps) & ~terminated
        done = terminated | truncated
        infos: list[dict[str, Any]] = [{} for _ in range(self.n_envs)]
        for b in np.flatnonzero(done):
            steps = int(self.t[b])
            infos[b] = {
                "success": bool(success[b]),
                "is_success": bool(success[b]),  # SB3's key: EvalCallback and the logger read it
                "steps": steps,
                "agent_rewards": self.episode_rewards[b].copy(),
                # Paper's "reward": the team's mean per-agent reward per step, over the episode.
                "mean_reward": float(self.episode_rewards[b].mean() / steps),
                **{key: value[b].item() if np.ndim(value[b]) == 0 else value[b].copy() for key, value in extra.items()},
            }
        return StepResult(self.observe(), self.communication(), rewards, terminated, truncated, infos)
