"""Evaluate policies on one env over the same seeded episodes: a table, CSV/JSON/Markdown, figures.

Every policy (see :mod:`ghc_gym.training.policies` for the specs) plays the episodes reset with
seeds ``seed, seed + 1, ..., seed + episodes - 1``. A spec may stand for several policies (a glob
over training runs, one per training seed): the return is then the mean over them of their mean
over the episodes, with the std across them and the std over all episodes. Every entry is a
deterministic function of the policies and seeds (no wall times), so the same evaluation gives
the same table.

Columns: ``iqm``, the interquartile mean of the policy's returns over its training seeds and
episodes, with ``iqm_low`` and ``iqm_high``, the 95 % stratified-bootstrap interval of a policy
with two or more training seeds (:mod:`ghc_gym.training.statistics`); ``return`` (mean,
``std_seeds`` across training seeds, ``std_episodes``); per task the
mean error norm over the episode's steps [m or rad]; ``limit_activity``, the fraction of steps in
which a joint bound was active; ``jerk``, the joint-jerk integral
``sum_k ||q''_k - q''_{k-1}||_1`` over every control tick [rad/s^2]; ``torque_rate``, the root
mean square torque rate of the ticks [1/s of the torque range]; ``torque_variation``, the
episode's torque variation [torque ranges] (all three from :mod:`~ghc_gym.envs.smoothness`);
``fallbacks``, steps in which a QP failed; ``velocity_violations``, ``position_violations`` and
``saturated_ticks``, control ticks beyond the velocity bound, outside the position range and at
the torque bound, and ``energy``, the torques' work ``sum |tau . v| dt`` [J]
(:mod:`~ghc_gym.envs.limit_meter`); ``collisions``, steps with a collision (envs with obstacles);
``switches``, steps whose action switched to another hierarchy (``info["switched"]``; a fixed
order other than the env's initial hierarchy counts one, its first step);
``ended_early``, the fraction of episodes that a failure or an unsafe state ended; ``length``,
steps per episode. With ``conditions`` (:mod:`~ghc_gym.envs.conditions`) every policy plays
under them, and ``condition`` names them. ``results.json`` also holds every episode's return
(``episode_returns[spec][policy][episode]``), for paired comparisons on the shared seeds.
"""

from __future__ import annotations

import argparse
import csv
import json
import re
import textwrap
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

from ghc_gym.envs.conditions import Conditions
from ghc_gym.machine import limit_threads
from ghc_gym.training.config import parse_kwargs
from ghc_gym.training.play_setups import own_setup_notices, policy_setups
from ghc_gym.training.policies import load_policies
from ghc_gym.training.run_setup import RunSetup
from ghc_gym.training.statistics import summarize

__all__ = [
    "add_evaluate_arguments",
    "condition_label",
    "evaluate",
    "evaluate_conditions",
    "main",
    "parse_condition",
    "run_episode",
    "with_conditions",
]


def make_env(env_id: str, env_kwargs: dict[str, Any], max_episode_steps: int | None, **extra: Any) -> gym.Env:
    """``gym.make`` with an optional episode-length limit."""
    import ghc_gym  # noqa: F401

    kwargs = {**env_kwargs, **extra}
    if max_episode_steps:
        kwargs["max_episode_steps"] = int(max_episode_steps)
    return gym.make(env_id, **kwargs)


def run_episode(
    env: gym.Env,
    policy: Any,
    seed: int,
    record: bool = False,
    frames: list | None = None,
    on_step: Callable[[Any, dict[str, Any]], None] | None = None,
) -> tuple[dict[str, float], dict[str, np.ndarray] | None]:
    """One episode of ``policy`` from ``env.reset(seed=seed)``.

    Args:
        env: the env (wrapped as the policy needs).
        policy: anything with ``predict``; a ``reset(seed)`` method is called first if it has one.
        seed: the reset seed.
        record: keep the time series (time, priorities, task errors) for figures.
        frames: if given, rendered frames are appended (the env needs ``render_mode="rgb_array"``).
        on_step: called with each step's action and ``info``, in order.

    Returns:
        ``(metrics, series)``; ``series`` is None unless ``record``.
    """
    if hasattr(policy, "reset"):
        policy.reset(seed)
    base = env.unwrapped
    obs, info = env.reset(seed=seed)
    names = list(base.task_names)
    total, steps, limits, fallbacks, jerk, rate_sq, variation = 0.0, 0, 0, 0, 0.0, 0.0, 0.0
    counts = dict.fromkeys(("velocity_violations", "position_violations", "saturated_ticks", "energy"), 0.0)
    collisions, switches = 0, 0
    errors = np.zeros(len(names))
    series: dict[str, list] = {"time": [], "alpha": [], "errors": []}
    if frames is not None:
        frames.append(env.render())
    episode_start = np.ones(1, dtype=bool)
    state = None
    while True:
        action, state = policy.predict(obs, state=state, episode_start=episode_start, deterministic=True)
        episode_start = np.zeros(1, dtype=bool)
        obs, reward, terminated, truncated, info = env.step(action)
        if on_step is not None:
            on_step(action, info)
        total += float(reward)
        steps += 1
        errors += [info["task_errors"][n] for n in names]
        limits += bool(info["active_limits"])
        fallbacks += bool(info["fallback"])
        jerk += info["jerk"]
        rate_sq += info["torque_rate"] ** 2
        variation += info["torque_variation"]
        for key in counts:
            counts[key] += info[key]
        collisions += bool(info.get("collision", False))
        switches += bool(info["switched"])
        if record:
            series["time"].append(info["time"])
            series["alpha"].append(np.asarray(info["alpha"]).ravel())
            series["errors"].append([info["task_errors"][n] for n in names])
            if hasattr(base, "phase"):  # reward phases: their index and the order their weights rank
                series.setdefault("phase", []).append(base.phase)
                series.setdefault("phase_order", []).append(base.scripted_hierarchy())
        if frames is not None:
            frames.append(env.render())
        if terminated or truncated:
            break
    metrics = {
        "return": total,
        **{f"error_{n}": float(e / steps) for n, e in zip(names, errors, strict=True)},
        "limit_activity": limits / steps,
        "jerk": jerk,
        "torque_rate": float(np.sqrt(rate_sq / steps)),
        "torque_variation": variation,
        "fallbacks": fallbacks,
        **counts,
        "collisions": collisions,
        "switches": switches,
        "ended_early": float("termination_reason" in info),
        "length": steps,
    }
    return metrics, ({k: np.array(v) for k, v in series.items()} if record else None)


def _summarize(label: str, per_policy: list[list[dict[str, float]]]) -> dict[str, Any]:
    returns = np.array([[m["return"] for m in eps] for eps in per_policy])
    stats = summarize(returns)
    row: dict[str, Any] = {
        "policy": label,
        "seeds": len(per_policy),
        "episodes": int(returns.size),
        "iqm": stats.iqm,
        "iqm_low": "" if stats.low is None else stats.low,
        "iqm_high": "" if stats.high is None else stats.high,
        "return": float(returns.mean(axis=1).mean()),
        "return_std_seeds": float(returns.mean(axis=1).std()),
        "return_std_episodes": float(returns.std()),
    }
    for key in per_policy[0][0]:
        if key != "return":
            row[key] = float(np.mean([m[key] for eps in per_policy for m in eps]))
    return row


def _fmt(value: Any) -> str:
    if isinstance(value, float):
        return f"{value:.4g}"
    return str(value)


def format_table(rows: list[dict[str, Any]], markdown: bool = False) -> str:
    """The rows as a plain-text or Markdown table."""
    keys = list(rows[0])
    cells = [[_fmt(r[k]) for k in keys] for r in rows]
    if markdown:
        lines = ["| " + " | ".join(keys) + " |", "|" + "---|" * len(keys)]
        return "\n".join(lines + ["| " + " | ".join(c) + " |" for c in cells]) + "\n"
    widths = [max(len(k), *(len(c[i]) for c in cells)) for i, k in enumerate(keys)]
    lines = ["  ".join(k.rjust(w) for k, w in zip(keys, widths, strict=True))]
    lines += ["  ".join(c.rjust(w) for c, w in zip(row, widths, strict=True)) for row in cells]
    return "\n".join(lines) + "\n"


def _slug(label: str) -> str:
    return re.sub(r"[^A-Za-z0-9]+", "_", label).strip("_")[:60] or "policy"


def _unit(name: str) -> str:
    return "rad" if name == "posture" else "m"


def plot_episode(series: dict[str, np.ndarray], task_names: Sequence[str], title: str, path: Path) -> None:
    """Figure of one episode: the priorities over time and the task errors."""
    from ghc_gym.plotting import pyplot, save

    plt = pyplot()
    path.parent.mkdir(parents=True, exist_ok=True)
    nt = len(task_names)
    fig, (ax_a, ax_e) = plt.subplots(2, 1, figsize=(11, 6), sharex=True)
    t = series["time"]
    alpha = series["alpha"].reshape(len(t), nt, nt)
    for i in range(nt):
        for j in range(nt):
            if i < j or (i == j and np.any(alpha[:, i, i] > 0)):
                label = f"alpha[{task_names[i]},{task_names[j]}]" if i != j else f"deleted {task_names[i]}"
                ax_a.plot(t, alpha[:, i, j], label=label)
    ax_a.set_ylabel("priority alpha_ij [-]")
    ax_a.set_ylim(-0.05, 1.05)
    ax_a.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8)
    ax_a.set_title("\n".join(textwrap.wrap(title, 90)), fontsize=10)
    for k, name in enumerate(task_names):
        ax_e.semilogy(t, np.maximum(series["errors"][:, k], 1e-9), label=f"{name} [{_unit(name)}]")
    ax_e.set_xlabel("time since reset [s]")
    ax_e.set_ylabel("task error norm [m or rad]")
    ax_e.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8)
    if "phase" in series:
        _mark_phases(ax_a, ax_e, t, series["phase"], series["phase_order"])
    save(fig, path)


def _mark_phases(ax_a: Any, ax_e: Any, t: np.ndarray, phase: np.ndarray, order: np.ndarray) -> None:
    """Dashed lines at the reward-phase changes; each phase labelled with the order of its weights."""
    starts = [0, *np.flatnonzero(np.diff(phase) != 0) + 1]
    for k, i in enumerate(starts):
        t0 = t[i] - (t[1] - t[0] if i > 0 and len(t) > 1 else 0.0)
        if i > 0:
            for ax in (ax_a, ax_e):
                ax.axvline(t0, color="0.4", linestyle="--", linewidth=0.8)
        ax_a.text(
            t0,
            0.5,
            f" phase {k + 1}\n reward\n {order[i]}",
            fontsize=7,
            va="center",
            color="0.3",
            transform=ax_a.get_xaxis_transform(),
        )


def write_video(frames: list[np.ndarray], path: Path, fps: int) -> Path:
    """Write frames as MP4 (imageio with ffmpeg), else as GIF; return the file written."""
    try:
        import imageio.v2 as imageio
    except ImportError as exc:  # pragma: no cover - depends on the install
        raise ImportError('--video needs imageio: pip install "ghc-gym[video]"') from exc
    try:
        imageio.mimsave(path.with_suffix(".mp4"), frames, fps=fps, macro_block_size=1)
        return path.with_suffix(".mp4")
    except Exception:  # no ffmpeg backend: fall back to GIF
        imageio.mimsave(path.with_suffix(".gif"), frames, duration=1.0 / fps)
        return path.with_suffix(".gif")


def evaluate(
    specs: Sequence[str],
    env_id: str | None = None,
    env_kwargs: dict[str, Any] | None = None,
    episodes: int = 10,
    seed: int = 0,
    max_episode_steps: int | None = None,
    out: str | Path | None = None,
    figures: bool = True,
    video: bool = False,
    verbose: bool = True,
    conditions: dict[str, float] | None = None,
) -> list[dict[str, Any]]:
    """Evaluate policy specs on the same seeded episodes.

    Args:
        specs: policy specs (``sb3:PATH``, ``fixed:1>2>3``, ``scripted``, ...).
        env_id: a ghc_gym env id (None: the env of the first learned policy's run). Learned
            policies play in their run's env set-up; a given ``env_id``, ``env_kwargs`` or
            ``max_episode_steps`` overrides it, and the row's ``setup`` column says so.
        env_kwargs: its keyword arguments (None: those of the run; see ``env_id``).
        episodes: episodes per policy, reset with seeds ``seed .. seed + episodes - 1``.
        seed: the first seed.
        max_episode_steps: episode length limit (None: the run's, else the registered one).
        out: folder for ``results.csv``, ``results.json``, ``results.md``, ``figures/`` and
            ``videos/`` (None: nothing written).
        figures: write a figure of the first episode of each policy.
        video: write a video of the first episode of each policy.
        verbose: print the table.
        conditions: env arguments of model mismatch, noise and delay (``{"mass_mismatch": 0.2}``;
            ``{}`` is the nominal model) under which every policy plays, in its own set-up
            otherwise (the ``condition`` column names them). They replace every condition argument
            of a run's set-up: a run trained with randomisation plays the condition, not its
            training's draws (:func:`with_conditions`).

    Returns:
        One row per spec (see the module docstring for the columns).
    """
    table, setups = policy_setups(specs, env_id, env_kwargs, max_episode_steps)
    if verbose:
        notices = own_setup_notices(
            table, setups, kwargs_given=env_kwargs is not None, steps_given=max_episode_steps is not None
        )
        for line in notices:
            print(line)
    env_id = table.env_id
    out_dir = Path(out) if out is not None else None
    if out_dir is not None:
        out_dir.mkdir(parents=True, exist_ok=True)
    rows = []
    episode_returns: dict[str, list[list[float]]] = {}
    played: dict[str, dict[str, Any]] = {}
    seeds = [seed + k for k in range(episodes)]
    for index, spec in enumerate(specs):
        slug = f"{index + 1:02d}_{_slug(spec)}"
        setup, note, runs = setups[spec]
        reference = make_env(setup.env_id, setup.env_kwargs, setup.max_episode_steps)
        policies = load_policies(spec, reference)
        if runs and len(runs) != len(policies):
            raise ValueError(f"{spec}: {len(policies)} runs now, {len(runs)} when the set-ups were read")
        per_policy = []
        runs_played = []
        for p_index, policy in enumerate(policies):
            play = runs[p_index] if runs else setup
            if conditions is not None:
                kwargs = with_conditions(play.env_kwargs, conditions)
                play = RunSetup(play.env_id, kwargs, play.max_episode_steps)
            runs_played.append(
                {
                    "env_id": play.env_id,
                    "env_kwargs": play.env_kwargs,
                    "max_episode_steps": play.max_episode_steps,
                }
            )
            env = make_env(play.env_id, play.env_kwargs, play.max_episode_steps)
            env = policy.wrap_env(env) if hasattr(policy, "wrap_env") else env
            results = []
            for k, s in enumerate(seeds):
                first = p_index == 0 and k == 0
                metrics, series = run_episode(
                    env, policy, s, record=first and figures and out_dir is not None
                )
                results.append(metrics)
                if series is not None:
                    plot_episode(
                        series,
                        env.unwrapped.task_names,
                        f"{play.env_id}, {spec}, seed {s}: return {metrics['return']:.1f}",
                        out_dir / "figures" / f"{slug}.png",
                    )
            env.close()
            per_policy.append(results)
            if video and p_index == 0 and out_dir is not None:
                venv = make_env(play.env_id, play.env_kwargs, play.max_episode_steps, render_mode="rgb_array")
                venv = policy.wrap_env(venv) if hasattr(policy, "wrap_env") else venv
                frames: list[np.ndarray] = []
                run_episode(venv, policy, seeds[0], frames=frames)
                (out_dir / "videos").mkdir(parents=True, exist_ok=True)
                written = write_video(frames, out_dir / "videos" / slug, venv.metadata["render_fps"])
                venv.close()
                if verbose:
                    print(f"wrote {written}")
        reference.close()
        row = _summarize(spec, per_policy)
        row["setup"] = note
        if conditions is not None:
            row["condition"] = condition_label(conditions)
        rows.append(row)
        played[spec] = {**runs_played[0], "note": note, "runs": runs_played}
        episode_returns[spec] = [[m["return"] for m in results] for results in per_policy]
    if verbose:
        print(format_table(rows), end="")
    if out_dir is not None:
        with (out_dir / "results.csv").open("w", newline="") as f:
            writer = csv.DictWriter(f, fieldnames=list(rows[0]))
            writer.writeheader()
            writer.writerows(rows)
        meta = {
            "conditions": conditions,
            "env_id": env_id,
            "env_kwargs": table.env_kwargs,
            "seeds": seeds,
            "max_episode_steps": table.max_episode_steps,
            "results": rows,
            "setups": played,
            "episode_returns": episode_returns,
        }
        (out_dir / "results.json").write_text(json.dumps(meta, indent=2))
        seeds_text = f"Seeds {seeds[0]}..{seeds[-1]}, env kwargs `{table.env_kwargs}`."
        header = f"# Evaluation on `{env_id}`\n\n{seeds_text}\n\n"
        (out_dir / "results.md").write_text(header + format_table(rows, markdown=True))
        if verbose:
            print(f"wrote {out_dir / 'results.csv'}, results.json, results.md and figures/ in {out_dir}")
    return rows


def with_conditions(env_kwargs: dict[str, Any], conditions: dict[str, float]) -> dict[str, Any]:
    """``env_kwargs`` with every condition argument at ``conditions``' value, or nominal if unnamed.

    A run trained under randomisation (``mass_mismatch=0.3`` in its set-up) evaluated under
    ``{"delay": 0.001}`` plays with the nominal masses and the delay only.
    """
    nominal = Conditions().as_dict()
    unknown = sorted(set(conditions) - set(nominal))
    if unknown:
        raise ValueError(f"conditions: unknown names {unknown}; known: {sorted(nominal)}")
    kept = {k: v for k, v in env_kwargs.items() if k not in nominal}
    return {**kept, **{k: v for k, v in conditions.items() if v != nominal[k]}}


def condition_label(conditions: dict[str, float]) -> str:
    """``"nominal"``, or ``"mass_mismatch=0.2,delay=0.005"``."""
    return ",".join(f"{k}={v:g}" for k, v in conditions.items()) or "nominal"


def parse_condition(text: str) -> dict[str, float]:
    """``"nominal"`` or ``NAME=VALUE[,NAME=VALUE...]`` with the names of the env's conditions.

    Raises:
        ValueError: an unknown name or a value that is not a number.
    """
    if text.strip() == "nominal":
        return {}
    known = list(Conditions().as_dict())
    out: dict[str, float] = {}
    for part in text.split(","):
        name, sep, value = part.partition("=")
        name = name.strip()
        if not sep or name not in known:
            raise ValueError(f"--condition {text!r}: give 'nominal' or NAME=VALUE pairs with NAME in {known}")
        try:
            out[name] = float(value)
        except ValueError:
            raise ValueError(f"--condition {text!r}: {name} must be a number, got {value!r}") from None
    Conditions(**out)  # checks the ranges, naming the argument
    return out


def evaluate_conditions(
    specs: Sequence[str],
    conditions: Sequence[dict[str, float]],
    out: str | Path | None = None,
    verbose: bool = True,
    **options: Any,
) -> list[dict[str, Any]]:
    """:func:`evaluate` once per condition (each in ``out/<condition>/``), and one table of all.

    Writes ``conditions.csv``, ``conditions.json`` and ``conditions.md`` in ``out``: one row per
    condition and policy.
    """
    out_dir = Path(out) if out is not None else None
    if verbose:
        table, setups = policy_setups(
            specs, options.get("env_id"), options.get("env_kwargs"), options.get("max_episode_steps")
        )
        notices = own_setup_notices(
            table,
            setups,
            options.get("env_kwargs") is not None,
            without=list(Conditions().as_dict()),
            steps_given=options.get("max_episode_steps") is not None,
        )
        for line in notices:
            print(line)
    rows: list[dict[str, Any]] = []
    for condition in conditions:
        label = condition_label(condition)
        sub = out_dir / _slug(label) if out_dir is not None else None
        rows += evaluate(specs, out=sub, verbose=False, conditions=dict(condition), **options)
    keys = ["condition", "policy"] + [k for k in rows[0] if k not in ("condition", "policy")]
    rows = [{k: r.get(k, "") for k in keys} for r in rows]
    if verbose:
        print(format_table(rows), end="")
    if out_dir is not None:
        out_dir.mkdir(parents=True, exist_ok=True)
        with (out_dir / "conditions.csv").open("w", newline="") as f:
            writer = csv.DictWriter(f, fieldnames=keys)
            writer.writeheader()
            writer.writerows(rows)
        (out_dir / "conditions.json").write_text(
            json.dumps({"conditions": list(conditions), "results": rows}, indent=2)
        )
        (out_dir / "conditions.md").write_text(format_table(rows, markdown=True))
    return rows


def add_evaluate_arguments(parser: argparse.ArgumentParser) -> argparse.ArgumentParser:
    """Add the options of ``ghc-gym evaluate`` to ``parser``."""
    parser.add_argument(
        "--policy",
        action="append",
        required=True,
        metavar="SPEC",
        help="sb3:PATH, sb3-expected:PATH, cmaes:PATH, fixed:1>2>3, alpha:V12,V13,V23, schedule:paper, "
        "scripted, random "
        "(repeatable)",
    )
    parser.add_argument(
        "--env",
        default=None,
        help="env id (default: the env of the first training run among the policies; learned "
        "policies play in their run's set-up unless --env, --env-kwargs or --max-episode-steps "
        "override it, which the table's setup column then says)",
    )
    parser.add_argument(
        "--env-kwargs",
        default=None,
        help="env keyword arguments: YAML/JSON mapping or file; merged into each run's own env kwargs "
        "by top-level key, a nested mapping such as action_options replacing the run's whole "
        '("{}" changes nothing: set a run\'s training-only term to play without it, e.g. '
        '"{jerk_weight: 0}")',
    )
    parser.add_argument("--episodes", type=int, default=10, help="seeded episodes per policy")
    parser.add_argument("--seed", type=int, default=0, help="first episode seed")
    parser.add_argument(
        "--max-episode-steps", type=int, default=None, help="episode limit (default: the run's or registered)"
    )
    parser.add_argument("--out", default="evaluation", help="output folder (default: %(default)s)")
    parser.add_argument("--no-figures", action="store_true", help="no episode figures")
    parser.add_argument("--video", action="store_true", help="an MP4 (or GIF) of one episode per policy")
    parser.add_argument(
        "--condition",
        action="append",
        default=None,
        metavar="COND",
        help="evaluate under model mismatch, noise or delay: 'nominal' or NAME=VALUE[,NAME=VALUE] "
        "with NAME in mass_mismatch, joint_damping, joint_friction, tip_mass, q_noise, v_noise, delay "
        "(repeatable: one table per condition and conditions.md of all)",
    )
    return parser


def run(args: argparse.Namespace) -> int:
    """Run ``ghc-gym evaluate`` from parsed arguments."""
    limit_threads()
    if args.episodes < 1:
        raise SystemExit("--episodes must be >= 1")
    try:
        env_kwargs = parse_kwargs(args.env_kwargs) if args.env_kwargs is not None else None
        conditions = [parse_condition(c) for c in args.condition] if args.condition else None
    except ValueError as exc:
        raise SystemExit(f"ghc-gym evaluate: {exc}") from exc
    options = {
        "env_id": args.env,
        "env_kwargs": env_kwargs,
        "episodes": args.episodes,
        "seed": args.seed,
        "max_episode_steps": args.max_episode_steps,
        "figures": not args.no_figures,
        "video": args.video,
    }
    if conditions is not None:
        evaluate_conditions(args.policy, conditions, out=args.out, **options)
    else:
        evaluate(args.policy, out=args.out, **options)
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``agents/evaluate.py``."""
    parser = add_evaluate_arguments(
        argparse.ArgumentParser(prog="evaluate", description=__doc__.splitlines()[0])
    )
    return run(parser.parse_args(argv))
