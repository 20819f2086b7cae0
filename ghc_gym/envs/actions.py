"""Priority parametrizations: how an action vector becomes a priority matrix ``alpha``.

Two parametrizations, both with values in [0, 1] (the env maps the ``Box(-1, 1)`` action affinely):

``"pairwise"`` (default)
    One value ``r_ij`` per unordered task pair ``i < j`` (the priority of ``j`` with respect to
    ``i``; ``alpha_ji = 1 - alpha_ij``, the paper's eq. 15 convention), then one activation
    ``a_k`` per deletable task (1 = active, 0 = deleted). The off-diagonal entries interpolate
    bilinearly between the four cases of :func:`~ghc_gym.controller.parse_hierarchy`: both active
    ``r_ij``; ``i`` deleted 1; ``j`` deleted 0 (a deleted task restricts no task); both deleted 0.5.
    So ``alpha_ji = 1 - alpha_ij`` holds for every action, and ``alpha_kk = 1 - a_k``.

``"full"``
    Every ``alpha_ij`` independently, row by row, the diagonal only for deletable tasks (it is 0
    for the others).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from ghc_gym.controller.priorities import validate_alpha

__all__ = ["PARAMETRIZATIONS", "PriorityParametrization"]

PARAMETRIZATIONS = ("pairwise", "full")


class PriorityParametrization:
    """Map between parameter vectors in [0, 1] and priority matrices.

    Args:
        task_names: the tasks, in order.
        kind: ``"pairwise"`` or ``"full"``.
        deletable: for each task, whether its ``alpha_kk`` is part of the parameters.
    """

    def __init__(self, task_names: Sequence[str], kind: str, deletable: Sequence[bool]) -> None:
        if kind not in PARAMETRIZATIONS:
            raise ValueError(f"parametrization must be one of {PARAMETRIZATIONS}, got {kind!r}")
        self.task_names = tuple(task_names)
        self.n_tasks = nt = len(self.task_names)
        self.kind = kind
        self.deletable = np.array(deletable, dtype=bool)
        if self.deletable.shape != (nt,):
            raise ValueError(f"deletable must have {nt} entries")
        self.pairs = [(i, j) for i in range(nt) for j in range(i + 1, nt)]
        self.deletable_tasks = [int(k) for k in np.flatnonzero(self.deletable)]
        if kind == "pairwise":
            self.size = len(self.pairs) + len(self.deletable_tasks)
        else:
            self.entries = [(i, j) for i in range(nt) for j in range(nt) if i != j or self.deletable[i]]
            self.size = len(self.entries)

    def labels(self) -> list[str]:
        """Human-readable name of each parameter."""
        n = self.task_names
        if self.kind == "pairwise":
            out = [f"alpha[{n[i]},{n[j]}]" for i, j in self.pairs]
            return out + [f"active[{n[k]}]" for k in self.deletable_tasks]
        return [f"alpha[{n[i]},{n[j]}]" for i, j in self.entries]

    def decode(self, params: np.ndarray) -> np.ndarray:
        """Priority matrix ``(nt, nt)`` of a parameter vector ``(size,)`` in [0, 1]."""
        p = np.asarray(params, dtype=float)
        nt = self.n_tasks
        if self.kind == "full":
            alpha = np.zeros((nt, nt))
            for (i, j), value in zip(self.entries, p, strict=True):
                alpha[i, j] = value
            return alpha
        r = p[: len(self.pairs)]
        act = np.ones(nt)
        act[self.deletable_tasks] = p[len(self.pairs) :]
        alpha = np.zeros((nt, nt))
        for (i, j), rij in zip(self.pairs, r, strict=True):
            ai, aj = act[i], act[j]
            alpha[i, j] = ai * aj * rij + (1 - ai) * aj + 0.5 * (1 - ai) * (1 - aj)
            alpha[j, i] = 1.0 - alpha[i, j]
        np.fill_diagonal(alpha, 1.0 - act)
        return alpha

    def encode(self, alpha: np.ndarray, atol: float = 1e-9) -> np.ndarray:
        """Parameters that decode to ``alpha``.

        Raises:
            ValueError: ``alpha`` cannot be represented (e.g. a non-deletable task with
                ``alpha_kk != 0``, or, pairwise, ``alpha_ji != 1 - alpha_ij``).
        """
        a = validate_alpha(alpha, self.n_tasks)
        fixed = ~self.deletable
        if np.any(np.abs(np.diag(a)[fixed]) > atol):
            names = [self.task_names[k] for k in np.flatnonzero(fixed & (np.abs(np.diag(a)) > atol))]
            raise ValueError(f"tasks {names} cannot be deleted here: their alpha_kk must be 0")
        if self.kind == "full":
            return np.array([a[i, j] for i, j in self.entries])
        act = 1.0 - np.diag(a)
        r = np.empty(len(self.pairs))
        for k, (i, j) in enumerate(self.pairs):
            ai, aj = act[i], act[j]
            if ai * aj > 1e-12:
                base = (1 - ai) * aj + 0.5 * (1 - ai) * (1 - aj)
                r[k] = np.clip((a[i, j] - base) / (ai * aj), 0.0, 1.0)
            else:
                r[k] = 0.5  # irrelevant when either task is deleted
        params = np.concatenate([r, act[self.deletable_tasks]])
        back = self.decode(params)
        if not np.allclose(back, a, atol=1e-6):
            worst = np.unravel_index(np.argmax(np.abs(back - a)), a.shape)
            raise ValueError(
                "alpha is not representable in the pairwise parametrization (it needs "
                f"alpha_ji = 1 - alpha_ij); entry {tuple(int(x) for x in worst)} differs by "
                f"{np.abs(back - a).max():.3g}. Use parametrization='full' for arbitrary matrices."
            )
        return params
