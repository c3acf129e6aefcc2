"""An environment's `render()`: draw/scene.py's museum frame (the animation's) of the museum now,
with the robots' trails over the last TRAIL_S seconds of steps."""

from __future__ import annotations

from collections import deque
from typing import Optional

import numpy as np

from ..config.schema import Memory, MuseumConfig
from ..engine.vector import Museums
from ..model.rules import eq1

TRAIL_S = 10.0  # seconds of trail, as the animation's default


class Frames:
    """What the frames of museum 0 of `museums` need, recorded at every observation (reset and
    step, drawn or not: a trail spans steps not rendered), and the scene drawing them, built at
    the first `rgb` (it imports Matplotlib)."""

    def __init__(self, c: MuseumConfig, museums: Museums):
        self.config, self.museums = c, museums
        self.trail: deque = deque(maxlen=int(TRAIL_S / c.world.dt) + 2)  # at least the scene's trail of steps
        self.scene = None

    def clear(self) -> None:
        self.trail.clear()
        if self.scene is not None and self.scene.heat is not None:
            first, norm = self._first_scale(), self.scene.heat.norm
            if (first.vmin, first.vmax) != (norm.vmin, norm.vmax):
                self.scene.rescale(first)

    def record(self) -> None:
        rob = self.museums.state.rob
        self.trail.append(np.stack([rob.x[0], rob.y[0], rob.mode[0]], axis=1))

    def _first_scale(self):
        """One memory update's change either way: G grows from 0 by such steps (rescaled as it does)."""
        from matplotlib.colors import TwoSlopeNorm

        sp = self.config.search_policy
        return TwoSlopeNorm(vmin=-sp.preference_sub, vcenter=0.0, vmax=sp.preference_add)

    def rgb(self) -> np.ndarray:
        """The frame of the museum now, (H, W, 3) uint8."""
        from ..draw.scene import MuseumScene

        c, m = self.config, self.museums
        memory: Optional[np.ndarray] = None
        if self.scene is None:
            shown = c.search_policy.memory is not Memory.none
            self.scene = MuseumScene(c, 1, self._first_scale() if shown else None, TRAIL_S)
        if self.scene.heat is not None:
            F1, F2 = m.state.mem.F1[0], m.state.mem.F2[0]
            memory = np.array([eq1(F1, F2, cell) for cell in range(F1.shape[1])])
            norm = self.scene.heat.norm
            if memory.min() < norm.vmin or memory.max() > norm.vmax:  # twice as wide: a few redraws an episode
                from matplotlib.colors import TwoSlopeNorm

                self.scene.rescale(TwoSlopeNorm(vmin=min(norm.vmin, 2.0 * memory.min()), vcenter=0.0,
                                                vmax=max(norm.vmax, 2.0 * memory.max())))
        tgt = m.state.tgt
        targets = np.stack([tgt.x[0], tgt.y[0], tgt.state[0]], axis=1)
        self.scene.show(int(m.clock.t[0]), np.array(self.trail)[-(self.scene.trail + 1):], targets, memory)
        return np.array(self.scene.image())
