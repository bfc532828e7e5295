"""``EdgeNoiseRolloutBuffer``: SB3's dict rollout buffer plus the Gumbel noise of each step's sampled edges."""

from __future__ import annotations

from collections.abc import Callable, Generator
from typing import Any

import numpy as np
from stable_baselines3.common.buffers import DictRolloutBuffer


class EdgeNoiseRolloutBuffer(DictRolloutBuffer):
    """A ``DictRolloutBuffer`` that also stores the logistic noise the CDN drew for each step's edges.

    PPO's ratio compares the probability of the rollout's actions before and after an update. The CDN samples
    its edges, so the update must see the edges the actions were taken with: drawing new edges would change
    the policy's input and make the ratio noise (at N=15, a freshly initialised filter gave approx_kl above 20
    in the first updates). The noise is stored, not the edges: the update recomputes the hard edges
    ``1[f(KL) + noise > 0]`` from the current f, so the straight-through gradient still reaches f.

    :param noise_source: called once per ``add``: the noise of the step's edges, ``(n_envs, N, N)``, or None
    """

    noise_source: Callable[[], np.ndarray | None] | None = None

    def reset(self) -> None:
        super().reset()
        n = self.obs_shape["comm"][-1]
        self.edge_noise = np.zeros((self.buffer_size, self.n_envs, n, n), dtype=np.float32)
        self.noise_stored = True
        self.last_indices: np.ndarray | None = None
        self._flat_noise: np.ndarray | None = None

    def add(self, *args: Any, **kwargs: Any) -> None:
        noise = self.noise_source() if self.noise_source is not None else None
        if noise is None or noise.shape != self.edge_noise.shape[1:]:
            self.noise_stored = False  # e.g. a deterministic rollout: the update then draws fresh noise
        else:
            self.edge_noise[self.pos] = noise
        super().add(*args, **kwargs)

    def get(self, batch_size: int | None = None) -> Generator[Any, None, None]:
        if not self.generator_ready:
            self._flat_noise = self.swap_and_flatten(self.edge_noise)
        yield from super().get(batch_size)

    def _get_samples(self, batch_inds: np.ndarray, env: Any = None) -> Any:
        self.last_indices = batch_inds
        return super()._get_samples(batch_inds, env)

    def noise_of_last_samples(self) -> np.ndarray | None:
        """The stored noise in the order of the last batch ``get`` returned (None if any step lacked it)."""
        if not self.noise_stored or self._flat_noise is None or self.last_indices is None:
            return None
        return self._flat_noise[self.last_indices]
