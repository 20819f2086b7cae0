"""Where each evaluated policy plays: its run's env set-up, or the table's, and what differs.

A learned policy (``sb3:``, ``cmaes:``) plays in the env set-up of its training run (id, env
kwargs, episode limit); the command's ``--env``, ``--env-kwargs`` (merged by top-level key) and
``--max-episode-steps`` override it. :func:`policy_setups` resolves each spec's set-up and the
table's; :func:`own_setup_notices` says which policies play in other env arguments than the
table's, so that a training-only reward term is never scored unnoticed.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from ghc_gym.training.policies import spec_setup
from ghc_gym.training.run_setup import RunSetup

__all__ = ["override_setup", "own_setup_notices", "policy_setups"]

_MISSING = object()


def policy_setups(
    specs: Sequence[str], env_id: str | None, env_kwargs: dict[str, Any] | None, max_episode_steps: int | None
) -> tuple[RunSetup, dict[str, tuple[RunSetup, str]]]:
    """The table's env set-up, and each spec's set-up with a note on what the command overrode.

    Learned policies (``sb3:``, ``cmaes:``) play in their run's set-up; ``env_id``,
    ``env_kwargs`` and ``max_episode_steps`` (None: not given) override it, and the note says so.
    The others play in the table's set-up: the given one, else the first learned policy's.
    """
    learned = {spec: spec_setup(spec) for spec in specs}
    first = next((s for s in learned.values() if s is not None), None)
    if env_id is None and first is None:
        raise ValueError("give --env: no policy is a training run whose env could be used")
    base_id = env_id if env_id is not None else first.env_id
    if env_kwargs is not None:
        base_kwargs = dict(env_kwargs)
    else:
        base_kwargs = dict(first.env_kwargs) if first is not None and first.env_id == base_id else {}
    if max_episode_steps is not None:
        base_steps = max_episode_steps
    else:
        base_steps = first.max_episode_steps if first is not None and first.env_id == base_id else None
    table = RunSetup(base_id, base_kwargs, base_steps)
    out: dict[str, tuple[RunSetup, str]] = {}
    for spec, run in learned.items():
        if run is None:
            out[spec] = (table, "")
            continue
        setup, changed = override_setup(run, env_id, env_kwargs, max_episode_steps)
        out[spec] = (setup, "overridden: " + "; ".join(changed) if changed else "run")
    return table, out


def override_setup(
    run: RunSetup, env_id: str | None, env_kwargs: dict[str, Any] | None, max_episode_steps: int | None
) -> tuple[RunSetup, list[str]]:
    """A run's set-up with the command's overrides, and what they changed.

    Each run of a glob gets its own set-up overridden (not its first run's), so runs trained in
    different env kwargs keep what the command does not set.

    Args:
        run: the run's training set-up.
        env_id: the command's env id (None: not given).
        env_kwargs: the command's env kwargs, merged by top-level key (None: not given).
        max_episode_steps: the command's episode limit (None: not given).

    Returns:
        The set-up to play in, and one phrase per overridden item (empty: the run's own).
    """
    changed = []
    setup_id, kwargs, steps = run.env_id, dict(run.env_kwargs), run.max_episode_steps
    if env_id is not None and env_id != setup_id:
        changed.append(f"env {env_id} (trained on {setup_id})")
        setup_id = env_id
    if env_kwargs:
        differing = {k: v for k, v in env_kwargs.items() if kwargs.get(k, _MISSING) != v}
        if differing:
            changed.append(f"env kwargs {differing}")
        kwargs.update(env_kwargs)
    if max_episode_steps is not None and max_episode_steps != steps:
        changed.append(f"max_episode_steps {max_episode_steps} (trained with {steps})")
        steps = max_episode_steps
    return RunSetup(setup_id, kwargs, steps), changed


def own_setup_notices(
    table: RunSetup,
    setups: dict[str, tuple[RunSetup, str]],
    kwargs_given: bool = True,
    without: Sequence[str] = (),
) -> list[str]:
    """Lines that say which policies play in env kwargs or episode limits other than the table's.

    Overrides are merged into a run's env kwargs by top-level key, so a run trained with a shaping
    term (say ``jerk_weight``) keeps it unless the command sets it (``--env-kwargs "{jerk_weight:
    0}"``): its return then includes the term. One line per learned spec (its first run, for a
    glob) whose env or kwargs differ from the table's, naming the differing and the missing
    keys; with ``kwargs_given`` False and the table's kwargs taken from a run, one line saying
    that the other policies play in them; one line per learned spec whose episode limit differs
    from the table's.

    Args:
        table: the table's set-up.
        setups: each spec's set-up and note (:func:`policy_setups`).
        kwargs_given: whether the command gave env kwargs.
        without: keys left out of the comparison (the condition arguments a condition replaces).
    """

    def strip(kwargs: dict[str, Any]) -> dict[str, Any]:
        return {k: v for k, v in kwargs.items() if k not in without}

    table_kwargs = strip(table.env_kwargs)
    lines = []
    if not kwargs_given and table_kwargs and any(note == "" for _, note in setups.values()):
        lines.append(
            f"note: the table's env kwargs {table_kwargs} are the first run's: the policies that are "
            "not training runs play in them (give --env-kwargs to choose)"
        )
    for spec, (setup, note) in setups.items():
        if note == "":
            continue
        if setup.env_id != table.env_id:
            lines.append(f"note: {spec} plays in {setup.env_id}, not the table's {table.env_id}")
            continue
        kwargs = strip(setup.env_kwargs)
        if kwargs != table_kwargs:
            extra = {k: v for k, v in kwargs.items() if table_kwargs.get(k, _MISSING) != v}
            missing = sorted(set(table_kwargs) - set(kwargs))
            lines.append(
                f"note: {spec} plays with its run's env kwargs {extra}"
                + (f" and without the table's {missing}" if missing else "")
                + f" (the table's: {table_kwargs}; its return includes any reward term they set; "
                "--env-kwargs sets a key)"
            )
        if setup.max_episode_steps != table.max_episode_steps:
            lines.append(
                f"note: {spec} plays episodes of its run's limit, {_limit(setup.max_episode_steps)} steps "
                f"(the table's: {_limit(table.max_episode_steps)}; --max-episode-steps sets it)"
            )
    return lines


def _limit(steps: int | None) -> str:
    return "the registered" if steps is None else str(steps)
