"""BenchMARL's MAPPO on VMAS simple_spread with the batch of ours, for ``benchmarks/peer.py`` (the [peer] extra).

pyg-lib, which PyG's ``radius_graph`` needs, has no wheel for this machine; :func:`radius_graph` is the same graph
as one dense distance computation over equal-sized graphs (what BenchMARL builds), installed in its place.
"""

from __future__ import annotations

import time

import torch as th
import torch_geometric.nn.conv
import torch_geometric.nn.pool
from benchmarl.algorithms import MappoConfig
from benchmarl.environments.vmas.common import VmasClass
from benchmarl.experiment import Callback, Experiment, ExperimentConfig
from benchmarl.models import GnnConfig, MlpConfig, SequenceModelConfig
from torchrl.envs.libs.vmas import VmasEnv
from vmas.scenarios.mpe.simple_spread import Scenario as SimpleSpread

COMM_RANGE = 1.5
HIDDEN = 64
#: envs per team size, as ours (train_throughput.N_ENVS)
N_ENVS = {6: 32, 29: 8}


def radius_graph(pos: th.Tensor, r: float, batch: th.Tensor, loop: bool = False, **_: object) -> th.Tensor:
    """PyG's ``radius_graph`` (edges ``source -> target`` within ``r``, same graph only) for graphs of equal size."""
    n_graphs = int(batch.max()) + 1
    n = pos.shape[0] // n_graphs
    points = pos.view(n_graphs, n, -1)
    near = th.cdist(points, points) <= r
    if not loop:
        near &= ~th.eye(n, dtype=th.bool, device=pos.device)
    graph, target, source = near.nonzero(as_tuple=True)
    return th.stack([source + graph * n, target + graph * n])


torch_geometric.nn.pool.radius_graph = radius_graph


class SpreadWithPositions(SimpleSpread):
    """simple_spread whose observation also names the agent's position (what a ``from_pos`` GNN reads)."""

    def observation(self, agent):
        return {"pos": agent.state.pos, "observation": super().observation(agent)}


class SpreadTask(VmasClass):
    """The BenchMARL task of :class:`SpreadWithPositions`, discrete actions."""

    def get_env_fun(self, num_envs, continuous_actions, seed, device):
        config = dict(self.config)
        return lambda: VmasEnv(scenario=SpreadWithPositions(), num_envs=num_envs, continuous_actions=False,
                               seed=seed, device=device, categorical_actions=True, **config)  # fmt: skip


class IterationTimes(Callback):
    """The time of every collected batch: consecutive differences are whole iterations (train, then collect)."""

    def __init__(self) -> None:
        super().__init__()
        self.stamps: list[float] = []

    def on_batch_collected(self, batch) -> None:
        self.stamps.append(time.perf_counter())


def experiment(model: str, n_agents: int, epochs: int, iterations: int, folder: str):
    """A MAPPO experiment of ``iterations`` iterations; returns it, its timer and the frames per iteration."""
    n_envs = N_ENVS[n_agents]
    config = ExperimentConfig.get_from_yaml()
    settings = dict(
        loggers=[], create_json=False, evaluation=False, render=False, checkpoint_at_end=False, checkpoint_interval=0,
        prefer_continuous_actions=False, sampling_device="cpu", train_device="cpu", buffer_device="cpu",
        on_policy_collected_frames_per_batch=n_envs * 128, on_policy_n_envs_per_worker=n_envs,
        on_policy_minibatch_size=1024, on_policy_n_minibatch_iters=epochs, max_n_iters=iterations, max_n_frames=None,
        save_folder=folder,
    )  # fmt: skip
    for key, value in settings.items():
        setattr(config, key, value)
    mlp = MlpConfig(num_cells=[HIDDEN, HIDDEN], activation_class=th.nn.Tanh, layer_class=th.nn.Linear)
    actor = mlp
    if model == "gnn":
        gnn = GnnConfig(
            topology="from_pos", edge_radius=COMM_RANGE, self_loops=False,
            gnn_class=torch_geometric.nn.conv.GATv2Conv, gnn_kwargs={"add_self_loops": True},
            position_key="pos", pos_features=2, velocity_key=None, vel_features=0, exclude_pos_from_node_features=False,
        )  # fmt: skip
        head = MlpConfig(num_cells=[HIDDEN], activation_class=th.nn.Tanh, layer_class=th.nn.Linear)
        actor = SequenceModelConfig(model_configs=[gnn, head], intermediate_sizes=[HIDDEN])
    task = SpreadTask(name="simple_spread_positions", config={"n_agents": n_agents, "obs_agents": True, "max_steps": 50})
    timer = IterationTimes()
    run = Experiment(task=task, algorithm_config=MappoConfig.get_from_yaml(), model_config=actor,
                     critic_model_config=mlp, seed=0, config=config, callbacks=[timer])  # fmt: skip
    return run, timer, n_envs * 128
