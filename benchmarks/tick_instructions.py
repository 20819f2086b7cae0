"""Instructions per control tick of random-action env steps, counted by valgrind's callgrind.

Wall-clock throughput (``throughput.py``) needs an idle machine; an instruction count does not:
callgrind counts the instructions a process executes, the same for the same binary, inputs and
environment whatever else runs. Each env is played twice under callgrind with seeded random
actions, ``--steps-low`` and ``--steps-high`` env steps after the same start (imports, model
loading, reset); the difference of the two totals over the difference of their control ticks is
the instructions of one tick, start-up excluded. With ``--before`` and ``--after`` interpreters
(two installs, e.g. two worktrees), both are counted and their ratio is printed.

    python benchmarks/tick_instructions.py --after .venv/bin/python \\
        --before ../base/.venv/bin/python --envs ghc_gym/KukaForce-v1 ghc_gym/KukaObstacle-v1

Needs ``valgrind`` on the PATH. Each run takes about 50x its native time (minutes per env).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import re
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

HERE = Path(__file__).resolve().parent

#: The played episode: seeded random actions, a reset when an episode ends.
CHILD = """
import sys
import gymnasium as gym
import ghc_gym
env_id, steps = sys.argv[1], int(sys.argv[2])
env = gym.make(env_id)
env.action_space.seed(0)
env.reset(seed=0)
ticks = 0
for _ in range(steps):
    _, _, terminated, truncated, _ = env.step(env.action_space.sample())
    ticks += env.unwrapped.control_substeps
    if terminated or truncated:
        env.reset()
print(ticks)
"""


#: Thread counts of the numerical libraries, set to 1 in the counted process.
THREAD_VARIABLES = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")


def count(python: str, env_id: str, steps: int) -> tuple[int, int]:
    """``(instructions, control ticks)`` of one callgrind run of ``steps`` random env steps."""
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "callgrind.out"
        cmd = ["valgrind", "--tool=callgrind", f"--callgrind-out-file={out}", python, "-c", CHILD]
        # One thread per library: a BLAS thread spin-waiting would add instructions by scheduling.
        env = os.environ | dict.fromkeys(THREAD_VARIABLES, "1")
        done = subprocess.run([*cmd, env_id, str(steps)], capture_output=True, text=True, check=True, env=env)
    found = re.findall(r"Collected\s*:\s*(\d+)", done.stderr)
    if not found:
        raise RuntimeError(f"callgrind printed no instruction count:\n{done.stderr[-2000:]}")
    return int(found[-1]), int(done.stdout.split()[-1])


def per_tick(python: str, env_id: str, low: int, high: int) -> dict[str, float]:
    """Instructions per control tick of ``env_id`` from two runs (``low`` and ``high`` steps)."""
    i_low, t_low = count(python, env_id, low)
    i_high, t_high = count(python, env_id, high)
    return {
        "instructions_per_tick": (i_high - i_low) / (t_high - t_low),
        "ticks": t_high - t_low,
        "instructions_low": i_low,
        "instructions_high": i_high,
    }


def main(argv: list[str] | None = None) -> int:
    """Count, print the table and write the JSON."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--after", default=sys.executable, help="interpreter of the install measured")
    parser.add_argument("--before", default=None, help="interpreter of an install to compare with")
    parser.add_argument(
        "--envs",
        nargs="+",
        default=[f"ghc_gym/Kuka{n}-v1" for n in ("PrioritySwitch", "Lemniscate", "Force", "Obstacle")],
    )
    parser.add_argument("--steps-low", type=int, default=20)
    parser.add_argument("--steps-high", type=int, default=120)
    parser.add_argument("--out", type=Path, default=HERE / "results" / "tick_instructions.json")
    args = parser.parse_args(argv)
    if shutil.which("valgrind") is None:
        parser.error("valgrind is not on the PATH (apt-get install valgrind)")
    if not 0 < args.steps_low < args.steps_high:
        parser.error("--steps-low and --steps-high must satisfy 0 < low < high")
    sides = {"after": args.after} | ({"before": args.before} if args.before else {})
    rows = []
    header = f"{'env':<32}" + "".join(f"{s + ' [instr/tick]':>24}" for s in sides)
    print(header + ("  after/before" if args.before else ""))
    for env_id in args.envs:
        row = {"env_id": env_id}
        for side, python in sides.items():
            row[side] = per_tick(python, env_id, args.steps_low, args.steps_high)
        line = f"{env_id:<32}" + "".join(f"{row[s]['instructions_per_tick']:>24,.0f}" for s in sides)
        if args.before:
            row["ratio"] = row["after"]["instructions_per_tick"] / row["before"]["instructions_per_tick"]
            line += f"  {row['ratio']:.3f}"
        print(line, flush=True)
        rows.append(row)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    meta = {"interpreters": sides, "steps": [args.steps_low, args.steps_high], "machine": platform.machine()}
    args.out.write_text(json.dumps({**meta, "rows": rows}, indent=2))
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
