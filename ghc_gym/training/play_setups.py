"""Where each evaluated policy plays: its run's env set-up, or the table's, and what differs.

A learned policy (``sb3:``, ``cmaes:``) plays in the env set-up of its training run (id, env
kwargs, episode limit); the command's ``--env``, ``--env-kwargs`` (merged by top-level key) and
``--max-episode-steps`` override it. :func:`policy_setups` resolves each spec's set-up and the
table's; :func:`own_setup_notices` says which policies play in other env arguments than the
table's, so that a training-only reward term is never scored unnoticed.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any, NamedTuple

from ghc_gym.training.expected_priorities import is_expected_spec
from ghc_gym.training.policies import played_setups, spec_setups
from ghc_gym.training.run_setup import RunSetup

__all__ = ["SpecSetup", "override_setup", "own_setup_notices", "policy_setups"]

_MISSING = object()


class SpecSetup(NamedTuple):
    """Where a spec's policies play.

    Attributes:
        setup: its first run's set-up with the command's overrides (the table's for a spec that is
            not a training run).
        note: ``""`` (not a training run), ``"run"`` (every run in its own set-up; ``"run (as
            expected priorities)"`` for ``sb3-expected``, on the priority layer) or
            ``"overridden: ..."`` (what the command changed in any of its runs).
        runs: each run's set-up with the overrides, in the order its policies load (empty for a
            spec that is not a training run).
    """

    setup: RunSetup
    note: str
    runs: tuple[RunSetup, ...] = ()


def policy_setups(
    specs: Sequence[str], env_id: str | None, env_kwargs: dict[str, Any] | None, max_episode_steps: int | None
) -> tuple[RunSetup, dict[str, SpecSetup]]:
    """The table's env set-up, and where each spec's policies play.

    Learned policies (``sb3:``, ``cmaes:``, ``rllib:``) play in their run's set-up, each run of a
    glob in its own; ``env_id``, ``env_kwargs`` and ``max_episode_steps`` (None: not given)
    override it, and the note says so. The others play in the table's set-up: the given one, else
    the first learned policy's first run's.

    Raises:
        ValueError: no ``env_id`` and no policy is a training run.
    """
    trained = {spec: spec_setups(spec, played=False) for spec in specs}
    # The table's set-up is a run's training set-up, not the one a spec plays it in (sb3-expected
    # plays a hierarchy run on the priority layer, where the baselines would lose their layer).
    first = next((runs[0] for runs in trained.values() if runs), None)
    if env_id is None and first is None:
        raise ValueError("give --env: no policy is a training run whose env could be used")
    base_id = env_id if env_id is not None else first.env_id
    run = first if first is not None and first.env_id == base_id else RunSetup(base_id, {}, None)
    table = RunSetup(
        base_id,
        dict(env_kwargs if env_kwargs is not None else run.env_kwargs),
        max_episode_steps if max_episode_steps is not None else run.max_episode_steps,
    )
    out: dict[str, SpecSetup] = {}
    for spec, runs in trained.items():
        if not runs:
            out[spec] = SpecSetup(table, "")
            continue
        played, changed = [], []
        for run_setup in played_setups(spec, runs):
            setup, phrases = override_setup(run_setup, env_id, env_kwargs, max_episode_steps)
            played.append(setup)
            changed += [p for p in phrases if p not in changed]
        note = "overridden: " + "; ".join(changed) if changed else "run"
        if is_expected_spec(spec):
            note += " (as expected priorities)"
        out[spec] = SpecSetup(played[0], note, tuple(played))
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
        changed.append(f"max_episode_steps {max_episode_steps} (trained with {_limit(steps)})")
        steps = max_episode_steps
    return RunSetup(setup_id, kwargs, steps), changed


def own_setup_notices(
    table: RunSetup,
    setups: dict[str, SpecSetup],
    kwargs_given: bool = True,
    without: Sequence[str] = (),
    steps_given: bool = True,
) -> list[str]:
    """Lines that say which policies play in env kwargs or episode limits other than the table's.

    Overrides are merged into a run's env kwargs by top-level key, so a run trained with a shaping
    term (say ``jerk_weight``) keeps it unless the command sets it (``--env-kwargs "{jerk_weight:
    0}"``): its return then includes the term. One line per learned run whose env or kwargs
    differ from the table's, naming the differing and the missing keys, and one per learned run
    whose episode limit differs (a run is ``spec``, or ``spec (run k of n)`` for a glob; a glob
    whose runs are alike gets its lines once, as ``spec (each of its n runs)``); when the table's
    env kwargs or episode limit were not given but taken from a run, one line saying that the
    policies that are not training runs play in them.

    Args:
        table: the table's set-up.
        setups: where each spec's policies play (:func:`policy_setups`).
        kwargs_given: whether the command gave env kwargs.
        without: keys left out of the comparison (the condition arguments a condition replaces).
        steps_given: whether the command gave the episode limit.

    Returns:
        The lines, in the order of the specs and their runs.
    """

    def strip(kwargs: dict[str, Any]) -> dict[str, Any]:
        return {k: v for k, v in kwargs.items() if k not in without}

    table_kwargs = strip(table.env_kwargs)
    lines = []
    others = any(entry.note == "" for entry in setups.values())
    taken = []
    if not kwargs_given and table_kwargs:
        taken.append(f"env kwargs {table_kwargs}")
    if not steps_given and table.max_episode_steps is not None:
        taken.append(f"episode limit ({_limit(table.max_episode_steps)})")
    if others and taken:
        lines.append(
            f"note: the table's {' and '.join(taken)} {'are' if len(taken) > 1 else 'is'} the first run's: "
            "the policies that are not "
            "training runs play in them (give --env-kwargs or --max-episode-steps to choose)"
        )
    for spec, entry in setups.items():
        notes = [_run_notes(run, table, table_kwargs, strip) for run in entry.runs]
        if not notes:  # not a training run: it plays in the table's set-up
            continue
        if len(notes) > 1 and all(n == notes[0] for n in notes):  # a glob of runs alike: its lines once
            notes, labels = notes[:1], [f"{spec} (each of its {len(entry.runs)} runs)"]
        elif len(notes) > 1:
            labels = [f"{spec} (run {k + 1} of {len(notes)})" for k in range(len(notes))]
        else:
            labels = [spec]
        lines += [
            f"note: {label}{text}" for label, texts in zip(labels, notes, strict=True) for text in texts
        ]
    return lines


def _run_notes(run: RunSetup, table: RunSetup, table_kwargs: dict[str, Any], strip: Any) -> list[str]:
    """What one run's set-up differs in from the table's: each text follows the run's name."""
    if run.env_id != table.env_id:
        return [f" plays in {run.env_id}, not the table's {table.env_id}"]
    out = []
    kwargs = strip(run.env_kwargs)
    if kwargs != table_kwargs:
        extra = {key: v for key, v in kwargs.items() if table_kwargs.get(key, _MISSING) != v}
        missing = sorted(set(table_kwargs) - set(kwargs))
        out.append(
            f" plays with its run's env kwargs {extra}"
            + (f" and without the table's {missing}" if missing else "")
            + f" (the table's: {table_kwargs}; its return includes any reward term they set; "
            "--env-kwargs sets a key)"
        )
    if run.max_episode_steps != table.max_episode_steps:
        out.append(
            f" plays episodes of its run's limit ({_limit(run.max_episode_steps)}; "
            f"the table's: {_limit(table.max_episode_steps)}; --max-episode-steps sets it)"
        )
    return out


def _limit(steps: int | None) -> str:
    return "the registered limit" if steps is None else f"{steps} steps"
