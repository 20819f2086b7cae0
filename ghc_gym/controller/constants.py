"""The rules both engines share, in one place.

The compiled engine receives these values at construction (``Settings`` in ``cpp/ghc_tick.hpp``,
the distance task's constants), the reference engine reads them here.
"""

from __future__ import annotations

__all__ = ["ACTIVE_TOL", "MIN_DISTANCE", "PENALTY_GROWTH", "TORQUE_REL_TOL", "TORQUE_TOL"]

#: A bound counts as active within this distance of it [rad/s; N m times max(1, tau_max)].
ACTIVE_TOL = 1e-6
#: Excess over a torque bound accepted from a solver and clipped away, per QP solved [N m]
#: (covers HQP's cascade margin) ...
TORQUE_TOL = 1e-4
#: ... plus this share of the largest bound.
TORQUE_REL_TOL = 1e-6
#: Growth of the slack penalty with a velocity's excess over its bound (see
#: ``Controller._slack_weight``), set by the fuzz (``benchmarks/fuzz.py``, 2,000 episodes): at 10
#: the limits gave way in 2 of 31,358 ticks where braking was possible (from a stretched arm at
#: 1.3x its velocity bounds; the same ticks hold with a 10x larger penalty), at 100 in none of
#: 34,523. It acts only past a bound: a state within its bounds has the penalty ``slack_weight``.
PENALTY_GROWTH = 100.0
#: Below this distance [m] from the obstacle the distance task pushes straight up (its direction
#: is undefined at the centre).
MIN_DISTANCE = 1e-9
