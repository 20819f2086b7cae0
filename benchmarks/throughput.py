"""Environment throughput: env steps and control ticks per second for every registered env id.

For each id of ``ghc_gym.envs.registration.ENV_SPECS`` and each engine (GHC on the compiled
engine, and on the reference engine with piqp: env kwargs ``controller_options={"engine": ...}``
and ``solver``), measured side by side in one run, these set-ups:

* ``single``: one env (``gymnasium.make``) stepped in one process, random actions;
* ``constant``: the same with one constant action (the hierarchy ``1>2>3``), first env only;
* ``subproc``: ``n_envs = 2`` envs in stable-baselines3's ``SubprocVecEnv`` (``make_vec_env``,
  ``start_method="spawn"``), stepped together; env steps count both envs.

``single`` and ``constant`` also report the env's own time per control tick around the
controller (``other``: the wall time per tick less the controller's ``compute_time``), which
includes ``mj_step`` (timed alone as ``mj_step``).

Random actions are sampled from the (seeded) action space; episodes that end are reset, and the resets
are timed with the steps (after an untimed reset and ``--warmup`` untimed steps). Control ticks per
second = env steps per second * ``control_substeps`` (20 by default).

Every configuration runs in a fresh process so that its peak memory (``resource.getrusage``
``ru_maxrss``) is its own: ``single`` reports that process; ``subproc`` reports the main process
and the largest worker (``RUSAGE_CHILDREN`` after the workers are joined: Linux reports the
largest child, not the sum), and their total as ``main + n_envs * largest worker`` (an upper bound).

    python benchmarks/throughput.py [--steps 300] [--quick] [--out FILE]
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")  # small matrices: BLAS threads only cost
os.environ.setdefault("OMP_NUM_THREADS", "1")

import argparse
import json
import multiprocessing as mp
import resource
import time
import traceback
from pathlib import Path

import numpy as np

from ghc_gym.machine import machine_info

N_ENVS = 2
PACKAGES = (
    "numpy",
    "gymnasium",
    "mujoco",
    "pin",
    "qpsolvers",
    "piqp",
    "daqp",
    "quadprog",
    "proxsuite",
    "stable_baselines3",
    "torch",
)


def _mb(kilobytes: int) -> float:
    return kilobytes / 1024.0  # Linux: ru_maxrss in kB


def _env_kwargs(engine: str) -> dict:
    return {"controller_options": {"engine": engine}, "solver": None if engine == "compiled" else "piqp"}


def _mj_step_us(env) -> float:
    """Median time of ``mj_step`` alone on a copy of the env's state [us]."""
    import copy

    import mujoco

    model, data = env.unwrapped.sim.model, copy.copy(env.unwrapped.sim.data)
    times = []
    for _ in range(1000):
        t0 = time.perf_counter()
        mujoco.mj_step(model, data)
        times.append(time.perf_counter() - t0)
    return float(np.median(times)) * 1e6


def run_single(env_id: str, engine: str, steps: int, warmup: int, seed: int, constant: bool = False) -> dict:
    import gymnasium as gym

    import ghc_gym  # noqa: F401 - registers the envs

    env = gym.make(env_id, **_env_kwargs(engine))
    assert env.unwrapped.controller.engine == engine
    env.action_space.seed(seed)
    env.reset(seed=seed)
    fixed = env.unwrapped.encode_action("1>2>3") if constant else None

    def action() -> np.ndarray:
        return fixed if constant else env.action_space.sample()

    substeps = env.unwrapped.control_substeps
    for _ in range(warmup):
        _, _, terminated, truncated, _ = env.step(action())
        if terminated or truncated:
            env.reset()
    episodes = fallback_ticks = 0
    controller_time = 0.0
    start = time.perf_counter()
    for _ in range(steps):
        _, _, terminated, truncated, info = env.step(action())
        controller_time += env.unwrapped.last_timing["controller_time"]
        fallback_ticks += int(info.get("fallback_ticks", 0))
        if terminated or truncated:
            episodes += 1
            env.reset()
    wall = time.perf_counter() - start
    mj_step_us = _mj_step_us(env)
    env.close()
    ticks = steps * substeps
    return {
        "other_us_per_tick": (wall - controller_time) / ticks * 1e6,
        "controller_us_per_tick": controller_time / ticks * 1e6,
        "mj_step_us": mj_step_us,
        "env_steps": steps,
        "wall_time_s": wall,
        "control_substeps": substeps,
        "episodes_ended": episodes,
        "fallback_ticks": fallback_ticks,
        "controller_share": controller_time / wall,
        "peak_rss_main_mb": _mb(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss),
        "peak_rss_worker_mb": None,
        "peak_rss_total_mb": _mb(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss),
    }


def run_subproc(env_id: str, engine: str, steps: int, warmup: int, seed: int) -> dict:
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.vec_env import SubprocVecEnv

    import ghc_gym  # noqa: F401 - registers the envs

    vec = make_vec_env(
        f"ghc_gym:{env_id}",  # "module:id": the spawned workers import ghc_gym, which registers the ids
        n_envs=N_ENVS,
        seed=seed,
        vec_env_cls=SubprocVecEnv,
        env_kwargs=_env_kwargs(engine),
        vec_env_kwargs={"start_method": "spawn"},
    )
    vec.action_space.seed(seed)
    vec.reset()
    substeps = vec.get_attr("control_substeps")[0]

    def actions() -> np.ndarray:
        return np.stack([vec.action_space.sample() for _ in range(N_ENVS)])

    for _ in range(warmup):
        vec.step(actions())
    episodes = fallback_ticks = 0
    start = time.perf_counter()
    for _ in range(steps):
        _, _, dones, infos = vec.step(actions())  # ended episodes are reset by the VecEnv
        episodes += int(np.sum(dones))
        fallback_ticks += sum(int(info.get("fallback_ticks", 0)) for info in infos)
    wall = time.perf_counter() - start
    vec.close()  # joins the workers, so that RUSAGE_CHILDREN covers them
    main = _mb(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss)
    worker = _mb(resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss)
    return {
        "env_steps": steps * N_ENVS,
        "wall_time_s": wall,
        "control_substeps": substeps,
        "episodes_ended": episodes,
        "fallback_ticks": fallback_ticks,
        "controller_share": None,
        "peak_rss_main_mb": main,
        "peak_rss_worker_mb": worker,
        "peak_rss_total_mb": main + N_ENVS * worker,
    }


def _child(conn, mode: str, env_id: str, engine: str, steps: int, warmup: int, seed: int) -> None:
    try:
        if mode == "subproc":
            conn.send(run_subproc(env_id, engine, steps, warmup, seed))
        else:
            conn.send(run_single(env_id, engine, steps, warmup, seed, constant=mode == "constant"))
    except BaseException:  # noqa: BLE001 - reported to the parent as a row
        conn.send({"error": traceback.format_exc()})
    finally:
        conn.close()


def run_config(mode: str, env_id: str, engine: str, steps: int, warmup: int, seed: int) -> dict:
    """Run one configuration in a fresh (spawned) process and return its numbers."""
    ctx = mp.get_context("spawn")
    parent, child = ctx.Pipe(duplex=False)
    start = time.perf_counter()
    proc = ctx.Process(target=_child, args=(child, mode, env_id, engine, steps, warmup, seed))
    proc.start()
    child.close()
    try:
        result = parent.recv()
    except EOFError:
        result = {"error": "the benchmark process died without a result"}
    proc.join()
    row = {
        "env_id": env_id,
        "mode": mode,
        "n_envs": N_ENVS if mode == "subproc" else 1,
        "engine": engine,
        "solver": "dual_active_set" if engine == "compiled" else "piqp",
    }
    row.update(result)
    row["process_time_s"] = time.perf_counter() - start  # including imports and env creation
    row["exitcode"] = proc.exitcode
    if "error" not in row:
        row["env_steps_per_s"] = row["env_steps"] / row["wall_time_s"]
        row["ticks_per_s"] = row["env_steps_per_s"] * row["control_substeps"]
        row["ms_per_env_step"] = 1e3 / row["env_steps_per_s"]
    return row


HEADER = (
    f"{'env id':30} {'mode':11} {'engine':9} | {'steps/s':>8} {'ticks/s':>8} {'ms/step':>8} {'ctrl':>5} "
    f"{'other':>6} {'mjstep':>6} | {'ended':>5} {'fallbk':>6} | "
    f"{'RSS main':>8} {'worker':>7} {'total':>7} [MB]"
)


def row_text(r: dict) -> str:
    head = f"{r['env_id']:30} {r['mode'] + ' x' + str(r['n_envs']):11} {r['engine']:9} | "
    if "error" in r:
        return head + "ERROR: " + r["error"].strip().splitlines()[-1]
    share = "" if r["controller_share"] is None else f"{r['controller_share']:.0%}"
    other = "" if "other_us_per_tick" not in r else f"{r['other_us_per_tick']:6.1f}"
    mj = "" if "mj_step_us" not in r else f"{r['mj_step_us']:6.1f}"
    worker = "" if r["peak_rss_worker_mb"] is None else f"{r['peak_rss_worker_mb']:7.0f}"
    return head + (
        f"{r['env_steps_per_s']:8.1f} {r['ticks_per_s']:8.0f} {r['ms_per_env_step']:8.2f} {share:>5} "
        f"{other:>6} {mj:>6} | "
        f"{r['episodes_ended']:5d} {r['fallback_ticks']:6d} | "
        f"{r['peak_rss_main_mb']:8.0f} {worker:>7} {r['peak_rss_total_mb']:7.0f}"
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--steps", type=int, default=300, help="timed steps (vec steps for subproc)")
    parser.add_argument("--warmup", type=int, default=5, help="untimed steps after the first reset")
    parser.add_argument(
        "--quick", action="store_true", help="a smoke run: 20 steps, subproc for one env only"
    )
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", type=Path, default=None, help="JSON file (default: results/throughput.json)")
    args = parser.parse_args()

    from ghc_gym.envs.registration import ENV_SPECS

    engines = ["compiled", "reference"]
    steps, warmup = args.steps, args.warmup
    if args.quick:
        steps, warmup = min(steps, 20), min(warmup, 2)
    default_name = "throughput_quick.json" if args.quick else "throughput.json"
    out = args.out or Path(__file__).parent / "results" / default_name
    print(
        f"env throughput, {steps} timed steps per configuration (subproc: vec steps of {N_ENVS} envs), "
        "random actions (constant: the action of 1>2>3); ctrl = share of the step time in the controller; "
        "other = env time per tick around the controller [us], mjstep = mj_step alone [us]; "
        "ended = episodes ended; fallbk = ticks with a failed QP"
    )
    print(HEADER)
    rows = []
    start = time.perf_counter()
    first_id = "ghc_gym/KukaPrioritySwitch-v1"
    for env_id in sorted(ENV_SPECS, key=lambda e: e != first_id):
        first = env_id == first_id
        modes = ["single"]
        if first:
            modes += ["constant", "subproc"]
        elif not args.quick:
            modes += ["subproc"]
        for mode in modes:
            for engine in engines:
                row = run_config(mode, env_id, engine, steps, warmup, args.seed)
                rows.append(row)
                print(row_text(row), flush=True)
    print("\ncompiled / reference engine, env steps per second, same run:")
    for r in rows:
        if r["engine"] != "compiled" or "error" in r:
            continue
        same = [x for x in rows if x["env_id"] == r["env_id"] and x["mode"] == r["mode"]]
        ref = next((x for x in same if x["engine"] == "reference"), None)
        if ref is not None and "error" not in ref:
            r["speedup_over_reference"] = r["env_steps_per_s"] / ref["env_steps_per_s"]
            print(f"  {r['env_id']:30} {r['mode']:9} {r['speedup_over_reference']:5.1f}x")
    wall = time.perf_counter() - start
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(
        json.dumps(
            {
                "benchmark": "throughput",
                "settings": {
                    "steps": steps,
                    "warmup_steps": warmup,
                    "seed": args.seed,
                    "quick": args.quick,
                    "engines": engines,
                    "n_envs_subproc": N_ENVS,
                    "env_kwargs": "controller_options={'engine': ...} and solver; the rest at its default",
                    "memory_note": (
                        "ru_maxrss; subproc: main = the process stepping the VecEnv, worker = the largest "
                        "worker (RUSAGE_CHILDREN), total = main + n_envs * worker (an upper bound)"
                    ),
                },
                "rows": rows,
                "machine": machine_info(PACKAGES),
                "wall_time_s": wall,
            },
            indent=2,
        )
    )
    print(f"\nwrote {out} ({wall:.0f} s)")


if __name__ == "__main__":
    main()
