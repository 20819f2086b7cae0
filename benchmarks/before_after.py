"""Two installs of ghc_gym measured side by side: the controller and throughput benchmarks, alternately.

Each round runs ``benchmarks/controller.py`` (KUKA, GHC on the compiled engine, all limits and the
equation of motion only) and ``benchmarks/throughput.py`` (single-process random actions, every
env) first with the ``--before`` interpreter and then with the ``--after`` one, each from its own
checkout; ``--rounds`` rounds in one session, with nothing else running. Reported: per row the
median over the rounds of each side and their ratio (after / before: above 1 is faster for
ticks/s, below 1 is faster for tick times), and the JSON of every run.

    python benchmarks/before_after.py --before ../base/.venv/bin/python --before-tree ../base \\
        --after .venv/bin/python [--rounds 5] [--out results/before_after.json]
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import tempfile
from pathlib import Path

HERE = Path(__file__).resolve().parent


def run(python: str, tree: Path, script: str, args: list[str], out: Path) -> dict:
    """Run one benchmark script of ``tree`` with ``python``; return its JSON."""
    cmd = [python, str(tree / "benchmarks" / script), *args, "--out", str(out)]
    subprocess.run(cmd, check=True, cwd=tree, stdout=subprocess.DEVNULL)
    return json.loads(out.read_text())


def controller_rows(data: dict) -> dict[str, float]:
    """Median tick time [us] per (limits, tasks) of the compiled GHC rows."""
    return {
        f"controller {r['limits']} nt={r['n_tasks']} [us]": 1e3 * r["median_ms"]
        for r in data["rows"]
        if r["engine"] == "compiled" and "median_ms" in r
    }


def throughput_rows(data: dict) -> dict[str, float]:
    """Random-action control ticks/s per env (single process, compiled engine)."""
    return {
        f"throughput {r['env_id'].split('/')[1]} [ticks/s]": r["ticks_per_s"]
        for r in data["rows"]
        if r["mode"] == "single" and r["engine"] == "compiled"
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--before", required=True, help="the interpreter of the install before")
    parser.add_argument("--before-tree", type=Path, required=True, help="its checkout")
    parser.add_argument("--after", required=True, help="the interpreter of the install after")
    parser.add_argument("--after-tree", type=Path, default=HERE.parent, help="its checkout (default: this)")
    parser.add_argument("--rounds", type=int, default=5)
    parser.add_argument("--ticks", type=int, default=2000, help="controller benchmark ticks per row")
    parser.add_argument("--steps", type=int, default=300, help="throughput benchmark steps per env")
    parser.add_argument("--out", type=Path, default=HERE / "results" / "before_after.json")
    args = parser.parse_args()
    sides = {
        "before": (args.before, args.before_tree.resolve()),
        "after": (args.after, args.after_tree.resolve()),
    }
    values: dict[str, dict[str, list[float]]] = {"before": {}, "after": {}}
    runs = []
    with tempfile.TemporaryDirectory() as tmp:
        for k in range(args.rounds):
            for side, (python, tree) in sides.items():
                c = run(
                    python,
                    tree,
                    "controller.py",
                    [
                        "--robots",
                        "kuka",
                        "--controllers",
                        "ghc",
                        "--engines",
                        "compiled",
                        "--ticks",
                        str(args.ticks),
                    ],
                    Path(tmp) / f"c_{side}_{k}.json",
                )
                t = run(
                    python,
                    tree,
                    "throughput.py",
                    ["--steps", str(args.steps)],
                    Path(tmp) / f"t_{side}_{k}.json",
                )
                for key, value in {**controller_rows(c), **throughput_rows(t)}.items():
                    values[side].setdefault(key, []).append(value)
                runs.append({"round": k, "side": side, "controller": c["rows"], "throughput": t["rows"]})
                print(f"round {k + 1}/{args.rounds} {side} done", flush=True)
    table = []
    print(
        f"\n{'row':48} {'before':>10} {'after':>10} {'after/before':>12}   (medians of {args.rounds} rounds)"
    )
    for key in values["before"]:
        if key not in values["after"]:
            continue
        b, a = statistics.median(values["before"][key]), statistics.median(values["after"][key])
        table.append({"row": key, "before": b, "after": a, "ratio": a / b})
        print(f"{key:48} {b:10.1f} {a:10.1f} {a / b:12.3f}")
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps({"rounds": args.rounds, "table": table, "runs": runs}, indent=1))
    print(f"\nwrote {args.out}")


if __name__ == "__main__":
    main()
