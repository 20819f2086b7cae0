"""Task targets shared by the demo, the environments and the paper experiments.

The paper's section 6.1 targets are not published; these are chosen like them: each target is
reachable on its own, but they conflict (the hierarchy decides which task wins). The elbow target
lies on the sphere around joint 2 that the elbow moves on (radius 0.40 m for the LWR); the
end-effector target is farther from it (0.66 m) than the wrist can reach (at most 0.39 + 0.128 m),
and the posture target is the straight-up pose, which satisfies neither.
"""

from __future__ import annotations

import numpy as np

__all__ = [
    "LWR_ELBOW_CENTER",
    "LWR_ELBOW_RADIUS",
    "PAPER_EE_TARGET",
    "PAPER_ELBOW_DIRECTION",
    "PAPER_TARGETS",
    "elbow_on_sphere",
]

#: Joint 2 of the LWR 4+ (the centre of the elbow's sphere) [m].
LWR_ELBOW_CENTER = np.array([0.0, 0.0, 0.3105])
#: Distance from joint 2 to joint 4 of the LWR 4+ [m].
LWR_ELBOW_RADIUS = 0.40
#: End-effector target of the priority-switching experiment [m].
PAPER_EE_TARGET = np.array([0.45, 0.2, 0.6])
#: Direction from joint 2 to the elbow target.
PAPER_ELBOW_DIRECTION = np.array([-0.5, 0.3, 0.8])


def elbow_on_sphere(
    direction: np.ndarray, center: np.ndarray = LWR_ELBOW_CENTER, radius: float = LWR_ELBOW_RADIUS
) -> np.ndarray:
    """Point of the elbow's reachable sphere in ``direction`` from its centre [m]."""
    d = np.asarray(direction, dtype=float)
    norm = np.linalg.norm(d)
    if not norm > 0:
        raise ValueError("direction must be non-zero")
    return np.asarray(center, dtype=float) + radius * d / norm


#: End-effector, elbow and posture targets for the LWR 4+ priority-switching experiment.
PAPER_TARGETS = {
    "ee": PAPER_EE_TARGET,
    "elbow": elbow_on_sphere(PAPER_ELBOW_DIRECTION),
    "posture": np.zeros(7),
}
