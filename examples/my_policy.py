"""An example policy for museum_lab, written by hand to show the protocol (not one of the paper's
controllers): each robot pulls towards the nearest target it senses, else towards the search goal
its world's search rule chose, at full strength until it is within 0.3 m.

    python -m museum_lab +experiment=evaluate policy.impl=examples.my_policy:make -m

(from the repository's root, so that `examples` is importable). What `make` is called with and
what `act` returns: museum_lab/policies/__init__.py.
"""

import numpy as np

from museum_lab.engine.observe import SELF, TARGET

NEAR = 0.3  # m: closer than this the pull fades, so a robot does not sit on its target


def make(spec):
    lay = spec.layout

    def act(obs):
        nearest = lay.target_rows(obs)[..., 0, :]  # targets are listed nearest first
        sensed = nearest[..., TARGET.PRESENT] == 1.0
        dx = np.where(sensed, nearest[..., TARGET.DX], obs[..., SELF.GOAL_DX])
        dy = np.where(sensed, nearest[..., TARGET.DY], obs[..., SELF.GOAL_DY])
        d = np.hypot(dx, dy)
        pull = np.minimum(1.0, d / NEAR) / np.where(d > 0.0, d, 1.0)  # unit direction, fading near
        return np.stack([dx * pull, dy * pull], axis=-1)

    return act
