"""Demonstration sources for ``fardp collect``, as policies the runtime drives like any other:

- :class:`Kinesthetic`: the operator guides the arm by hand at low impedance; the target follows the
  measured TCP pose, so the recorded ``tcp_target`` is where the hand took the arm.
- the simulator's scripted demonstrator stands in for a teleoperator on ``--robot sim`` (rehearsal,
  tests): the same recording path, a known-good trajectory.
"""
from __future__ import annotations

import numpy as np

from fardp.interfaces import WRENCH_HZ, PolicyStep

# Low translational/rotational stiffness for hand guiding (N/m, Nm/rad): the arm yields to a push of a
# few newtons yet holds itself against the residual of gravity compensation.
KINESTHETIC_STIFFNESS = (150.0, 150.0, 150.0, 10.0, 10.0, 10.0)


class Kinesthetic:
    def reset(self, seed: int | None = None) -> None:
        pass

    def act(self, obs: dict) -> PolicyStep:
        return PolicyStep(target=np.asarray(obs["tcp_pose"], dtype=np.float64).copy(), hold=1.0 / WRENCH_HZ,
                          info={})
