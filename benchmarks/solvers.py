"""The compiled tick's QP solver against maintained libraries, on QPs recorded from the envs.

Recorded problems: every control tick of closed-loop episodes of every registered env (both
presets, random actions and the env's scripted rule, the compiled engine), the reduced eq. 13
QP the tick solved (``CompiledEngine.last_problem``: minimise 1/2 x'Px + c'x subject to Gx <= h,
``x = [xi; s]``). Each recorded problem is solved again, from a cold start:

* ``dual_active_set``: the engine's own dense dual active-set solver (Goldfarb-Idnani), timed in
  C++ (``_engine.solve_recorded``), with the tick's hint (the slacks' diagonal block and their
  bound rows);
* ``eiquadprog``: the stack-of-tasks' Goldfarb-Idnani solver (``EiquadprogFast``, the one TSID
  uses), linked from its package, timed in C++ in the same call;
* ``daqp``: the dual active-set solver of Arnström et al., built into the engine from its pinned
  source release, called as the tick calls it (``solver="daqp"``: the problem copied into its
  dense row-major layout, then ``daqp_quadprog``, which sets up, factorises P, solves and frees
  its workspace), timed in C++ in the same call.

Reported: time per solve (median, p99) by number of active limit rows (torque and velocity rows;
the slacks' own bounds not counted), failures (a status other
than optimal), and agreement with the own solver (largest difference of the solutions, relative
difference of the objectives). The rule: keep the own solver only if it is at least 20 % faster
in median and in p99 than the best library, with no failures; otherwise use the library.

Then, in the tick: random-action control ticks per second of every env with ``solver=
"dual_active_set"`` and ``solver="daqp"``, alternated in rounds (``--tick-rounds``).

    python benchmarks/solvers.py [--steps 100] [--episodes 2] [--repeats 5] [--tick-rounds 3] [--out FILE]
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("OMP_NUM_THREADS", "1")

import argparse
import json
import time
from pathlib import Path

import gymnasium as gym
import numpy as np

import ghc_gym  # noqa: F401
from ghc_gym.controller import _engine
from ghc_gym.envs.registration import ENV_CLASSES
from ghc_gym.machine import machine_info

BUCKETS = ((0, 0), (1, 2), (3, 5), (6, 10**6))
#: The own solver first; the two libraries after it.
SOLVERS = ("dual_active_set", "daqp", "eiquadprog")
#: The solvers the compiled tick can run (``solver=`` of every env).
TICK_SOLVERS = ("dual_active_set", "daqp")
#: The own solver is kept only if it beats the best library by this share in median and p99.
KEEP_MARGIN = 0.20


def record(steps: int, episodes: int, seed: int) -> list[dict]:
    """The QPs of every tick of closed-loop episodes (compiled engine), with the tick's hint."""
    problems = []
    for env_id in sorted(ENV_CLASSES):
        for preset in ("paper", "real"):
            env = gym.make(env_id, preset=preset)
            base = env.unwrapped
            ctrl = base.controller
            engine = ctrl._fast
            n = ctrl.model.nv
            compute = ctrl.compute

            def recording(
                *args, _compute=compute, _engine=engine, _n=n, _lim=ctrl.limits, _id=env_id, _p=preset
            ):
                out = _compute(*args)
                qp = _engine.last_problem()
                m = 0 if qp.G is None else qp.G.shape[0]
                ns = _n if _lim is not None else 0
                problems.append(
                    {
                        "env": _id,
                        "preset": _p,
                        "P": qp.P,
                        "c": qp.q,
                        "G": np.zeros((0, qp.P.shape[0])) if qp.G is None else qp.G,
                        "h": np.zeros(0) if qp.h is None else qp.h,
                        "tail": ns,
                        "tail_row": m - ns if ns else -1,
                        "tick_solve_s": out.diagnostics.solve_time,
                    }
                )
                return out

            ctrl.compute = recording
            for k in range(episodes):
                obs, _ = env.reset(seed=seed + k)
                env.action_space.seed(seed + k)
                for _ in range(steps):
                    if k % 2:
                        action = base.encode_action(base.scripted_hierarchy(obs))
                    else:
                        action = env.action_space.sample()
                    obs, _, terminated, truncated, _ = env.step(action)
                    if terminated or truncated:
                        break
            env.close()
    return problems


def solve_all(problems: list[dict], repeats: int) -> dict[str, list[dict]]:
    """Every problem by every solver, timed in C++: status, time [s], solution."""
    results: dict[str, list[dict]] = {name: [] for name in SOLVERS}
    for p in problems:
        for name in SOLVERS:
            status, x, seconds, n_active, iterations = _engine.solve_recorded(
                name, p["P"], p["c"], p["G"], p["h"], p["tail"], p["tail_row"], repeats
            )
            results[name].append({"ok": status == 0, "s": seconds, "x": x})
    return results


def tick_rates(steps: int, rounds: int, seed: int) -> list[dict]:
    """Random-action control ticks per second of every env with each tick solver, alternated.

    Both solvers run in every round, one after the other on the same env and actions; the median
    over the rounds is kept, and the ratio daqp / own is taken per round (the two measured side by
    side) before its median.
    """
    rows = []
    for env_id in sorted(ENV_CLASSES):
        rates: dict[str, list[float]] = {name: [] for name in TICK_SOLVERS}
        for _ in range(rounds):
            for name in TICK_SOLVERS:
                env = gym.make(env_id, solver=name)
                substeps = env.unwrapped.control_substeps
                env.reset(seed=seed)
                env.action_space.seed(seed)
                actions = [env.action_space.sample() for _ in range(steps)]
                start = time.perf_counter()
                for action in actions:
                    _, _, terminated, truncated, _ = env.step(action)
                    if terminated or truncated:
                        env.reset()
                rates[name].append(steps * substeps / (time.perf_counter() - start))
                env.close()
        own, daqp = (np.array(rates[name]) for name in TICK_SOLVERS)
        rows.append(
            {
                "env": env_id,
                **{f"{name}_ticks_per_s": float(np.median(rates[name])) for name in TICK_SOLVERS},
                "daqp_over_own": float(np.median(daqp / own)),
            }
        )
    return rows


def objective(p: dict, x: np.ndarray) -> float:
    return float(0.5 * x @ p["P"] @ x + p["c"] @ x)


def active_limit_rows(p: dict, x: np.ndarray) -> int:
    """Limit rows (torque, velocity) active at ``x``; the slacks' own bounds are not counted."""
    rows = p["tail_row"] if p["tail_row"] >= 0 else p["h"].size
    if rows == 0:
        return 0
    G, h = p["G"][:rows], p["h"][:rows]
    return int(np.sum(G @ x >= h - 1e-9 * np.maximum(1.0, np.abs(h))))


def summarize(problems: list[dict], results: dict[str, list[dict]]) -> dict:
    own = results["dual_active_set"]
    active = np.array([active_limit_rows(p, r["x"]) for p, r in zip(problems, own, strict=True)])
    table = []
    for name, rows in results.items():
        ok = np.array([r["ok"] for r in rows])
        s = np.array([r["s"] for r in rows]) * 1e6
        entry = {
            "solver": name,
            "problems": len(rows),
            "failures": int((~ok).sum()),
            "median_us": float(np.median(s[ok])) if ok.any() else None,
            "p99_us": float(np.percentile(s[ok], 99)) if ok.any() else None,
            "by_active": {},
        }
        both = ok & np.array([r["ok"] for r in own])
        if name != "dual_active_set" and both.any():
            dx = [np.abs(r["x"] - o["x"]).max() for r, o, b in zip(rows, own, both, strict=True) if b]
            df = [
                abs(objective(p, r["x"]) - objective(p, o["x"])) / max(1.0, abs(objective(p, o["x"])))
                for p, r, o, b in zip(problems, rows, own, both, strict=True)
                if b
            ]
            entry["max_solution_difference"] = float(np.max(dx))
            entry["max_relative_objective_difference"] = float(np.max(df))
        for lo, hi in BUCKETS:
            sel = ok & (active >= lo) & (active <= hi)
            if sel.any():
                entry["by_active"][f"{lo}-{hi}" if hi < 10**6 else f">={lo}"] = {
                    "problems": int(sel.sum()),
                    "median_us": float(np.median(s[sel])),
                    "p99_us": float(np.percentile(s[sel], 99)),
                }
        table.append(entry)
    mine = table[0]
    libraries = [t for t in table[1:] if t["failures"] == 0 and t["median_us"] is not None]
    if not libraries:
        decision = "keep the own solver: every library failed on some recorded problem"
    else:
        best = min(libraries, key=lambda t: t["median_us"])
        faster = (
            mine["failures"] == 0
            and mine["median_us"] <= (1 - KEEP_MARGIN) * best["median_us"]
            and mine["p99_us"] <= (1 - KEEP_MARGIN) * min(t["p99_us"] for t in libraries)
        )
        decision = (
            f"keep the own solver: >= {KEEP_MARGIN:.0%} faster than {best['solver']} in median and p99, "
            "no failures"
            if faster
            else f"use {best['solver']}: the own solver is not {KEEP_MARGIN:.0%} faster in median and p99"
        )
    return {"table": table, "decision": decision}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--steps", type=int, default=100, help="env steps per episode (20 ticks each)")
    parser.add_argument("--episodes", type=int, default=2, help="episodes per env and preset")
    parser.add_argument("--repeats", type=int, default=5, help="solves per problem (the median is kept)")
    parser.add_argument(
        "--max-problems", type=int, default=6000, help="an even subsample of at most this many"
    )
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument(
        "--tick-steps", type=int, default=150, help="env steps per env and round in the tick part"
    )
    parser.add_argument(
        "--tick-rounds", type=int, default=3, help="alternating rounds of the tick part (0: none)"
    )
    parser.add_argument("--out", type=Path, default=Path(__file__).parent / "results" / "solvers.json")
    args = parser.parse_args()
    start = time.perf_counter()
    problems = record(args.steps, args.episodes, args.seed)
    if len(problems) > args.max_problems:
        keep = np.linspace(0, len(problems) - 1, args.max_problems).astype(int)
        problems = [problems[i] for i in keep]
    results = solve_all(problems, args.repeats)
    summary = summarize(problems, results)
    print(f"{len(problems)} recorded QPs ({args.repeats} cold solves each, median kept), times in us")
    print(f"{'solver':16} {'fail':>5} {'median':>8} {'p99':>8} | by active limit rows: median / p99 (count)")
    for t in summary["table"]:
        buckets = "  ".join(
            f"{k}: {v['median_us']:.2f}/{v['p99_us']:.2f} ({v['problems']})"
            for k, v in t["by_active"].items()
        )
        print(f"{t['solver']:16} {t['failures']:5d} {t['median_us']:8.2f} {t['p99_us']:8.2f} | {buckets}")
        if "max_solution_difference" in t:
            print(
                f"{'':16} agreement with the own solver: max |dx| {t['max_solution_difference']:.2e}, "
                f"max relative objective difference {t['max_relative_objective_difference']:.2e}"
            )
    print(summary["decision"])
    ticks = tick_rates(args.tick_steps, args.tick_rounds, args.seed) if args.tick_rounds > 0 else []
    if ticks:
        print(
            f"\nIn the tick: random-action control ticks/s, median of {args.tick_rounds} alternating rounds"
        )
        print(f"{'env':36} {'dual_active_set':>16} {'daqp':>10} {'daqp/own':>9}")
        for r in ticks:
            print(
                f"{r['env']:36} {r['dual_active_set_ticks_per_s']:16,.0f} {r['daqp_ticks_per_s']:10,.0f} "
                f"{r['daqp_over_own']:9.3f}"
            )
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(
        json.dumps(
            {
                "benchmark": "solvers",
                "settings": vars(args) | {"out": str(args.out)},
                "problems": len(problems),
                **summary,
                "in_the_tick": ticks,
                "machine": machine_info(("numpy", "eiquadprog", "daqp", "pin")),
                "wall_time_s": time.perf_counter() - start,
            },
            indent=1,
        )
    )
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
