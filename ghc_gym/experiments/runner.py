"""Run the paper experiments and write their data, figures, JSON summary and Markdown report.

Closed-loop runs go to worker processes (``spawn``, with ``OPENBLAS_NUM_THREADS=1`` unless the
caller set it: small matrices gain nothing from BLAS threads and two of them slow a 2-core
machine down); the timing runs go last, one at a time, so that nothing else competes for the CPU
while they are timed. Workers report their ticks to one progress bar.

Output directory layout::

    report.md            tables, checks and figures, paper figures beside ours
    results.json         settings, summaries, checks, run metadata, machine
    figures/*.png
    data/*.csv           every time series (``Settings.csv_rate`` rows per simulated second)
    data/timing_*.json   the timing rows
"""

from __future__ import annotations

import json
import multiprocessing as mp
import os
import queue
import time
from collections.abc import Sequence
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from dataclasses import asdict
from pathlib import Path
from typing import Any

from ghc_gym.experiments.base import Check, Experiment
from ghc_gym.experiments.common import Job, Settings
from ghc_gym.experiments.force import ForceExperiment
from ghc_gym.experiments.lemniscate import LemniscateExperiment
from ghc_gym.experiments.nonstrict import NonStrictExperiment
from ghc_gym.experiments.progress import ProgressBar
from ghc_gym.experiments.recording import Recording
from ghc_gym.experiments.report import write_report
from ghc_gym.experiments.switching import SwitchingExperiment
from ghc_gym.experiments.timing import TimingExperiment
from ghc_gym.machine import machine_info
from ghc_gym.plotting import pyplot

__all__ = ["EXPERIMENTS", "reproduce"]

#: Every experiment, by command-line name, in report order.
EXPERIMENTS: dict[str, Experiment] = {
    e.name: e
    for e in (
        SwitchingExperiment(),
        LemniscateExperiment(),
        ForceExperiment(),
        NonStrictExperiment(),
        TimingExperiment(),
    )
}
PACKAGES = ("ghc-gym", "numpy", "mujoco", "pin", "qpsolvers", "piqp", "daqp", "gymnasium", "matplotlib")

_queue: Any = None  # the worker's progress queue


def _init_worker(progress_queue: Any) -> None:
    global _queue
    _queue = progress_queue


def _report_ticks(n: int) -> None:
    if _queue is not None:
        _queue.put(n)


def _run_job(name: str, job: Job, settings: Settings) -> Any:
    return EXPERIMENTS[name].run(job, settings, progress=_report_ticks)


def _run_pool(
    jobs: Sequence[tuple[str, Job]], settings: Settings, workers: int, bar: ProgressBar
) -> dict[tuple[str, Job], Any]:
    """Run ``jobs`` in ``workers`` spawned processes, feeding ``bar``; results by job."""
    if not jobs:
        return {}
    ctx = mp.get_context("spawn")
    progress_queue = ctx.Queue()
    results: dict[tuple[str, Job], Any] = {}
    with ProcessPoolExecutor(
        max_workers=min(workers, len(jobs)),
        mp_context=ctx,
        initializer=_init_worker,
        initargs=(progress_queue,),
    ) as pool:
        pending: dict[Future, tuple[str, Job]] = {
            pool.submit(_run_job, name, job, settings): (name, job) for name, job in jobs
        }
        while pending:
            done, _ = wait(list(pending), timeout=0.25, return_when=FIRST_COMPLETED)
            _drain(progress_queue, bar)
            for future in done:
                name, job = pending.pop(future)
                try:
                    results[(name, job)] = future.result()  # re-raises a worker's error here
                except BaseException:
                    pool.shutdown(wait=False, cancel_futures=True)  # do not run the queued jobs
                    raise
                bar.update(0, status=f"done: {job.key}")
        _drain(progress_queue, bar)
    return results


def _drain(progress_queue: Any, bar: ProgressBar) -> None:
    while True:
        try:
            bar.update(progress_queue.get_nowait())
        except queue.Empty:
            return


def reproduce(
    experiments: Sequence[str] | None,
    out: Path,
    settings: Settings,
    workers: int = 2,
    show_progress: bool = True,
) -> dict[str, Any]:
    """Run experiments, analyse them and write everything into ``out``.

    Args:
        experiments: names from :data:`EXPERIMENTS` (all when None or empty).
        out: output directory (created).
        settings: run settings.
        workers: processes for the closed-loop runs.
        show_progress: draw a progress bar on stderr.

    Returns:
        The content of ``results.json``.

    Raises:
        ValueError: unknown experiment names or ``workers < 1``.
        ImportError: matplotlib is missing.

    Note:
        The runs go to ``spawn``-ed processes, which import the caller's main module: call this
        from under ``if __name__ == "__main__":`` in a script.
    """
    names = list(experiments or EXPERIMENTS)
    unknown = [n for n in names if n not in EXPERIMENTS]
    if unknown:
        raise ValueError(f"unknown experiments {unknown}; choose from {list(EXPERIMENTS)}")
    if workers < 1:
        raise ValueError(f"workers must be >= 1, got {workers!r}")
    names = [n for n in EXPERIMENTS if n in names]  # report order, no duplicates
    pyplot()  # fail now, not after minutes of runs, when matplotlib is missing
    for var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS"):
        os.environ.setdefault(var, "1")  # inherited by the spawned workers
    out = Path(out)
    (out / "figures").mkdir(parents=True, exist_ok=True)
    (out / "data").mkdir(parents=True, exist_ok=True)
    start = time.perf_counter()
    all_jobs = [(n, j) for n in names for j in EXPERIMENTS[n].jobs(settings)]
    loops = sorted((x for x in all_jobs if x[0] != "timing"), key=lambda x: -x[1].ticks)
    timing = [x for x in all_jobs if x[0] == "timing"]
    bar = ProgressBar(sum(j.ticks for _, j in all_jobs), "ghc-gym reproduce", enabled=show_progress)
    results = _run_pool(loops, settings, workers, bar)
    results.update(_run_pool(timing, settings, 1, bar))
    bar.close()

    summary: dict[str, Any] = {
        "settings": asdict(settings),
        "experiments": {},
        "runs": {},
        "machine": machine_info(PACKAGES),
    }
    reports = {}
    figures: dict[str, list[str]] = {}
    for name in names:
        exp = EXPERIMENTS[name]
        per_preset: dict[str, dict[str, Any]] = {}
        checks: list[Check] = []
        figures[name] = []
        for preset in settings.presets:
            runs = {j.variant: r for (n, j), r in results.items() if n == name and j.preset == preset}
            if not runs:
                continue
            for (n, j), r in results.items():
                if n == name and j.preset == preset:
                    _write_data(j, r, out / "data", settings)
                    summary["runs"][j.key] = r.meta if isinstance(r, Recording) else {"rows": len(r)}
            s = exp.analyse(preset, runs, settings)
            per_preset[preset] = s
            checks += exp.checks(preset, s)
            paths = exp.figures(preset, runs, s, settings, out / "figures")
            figures[name] += [str(p.relative_to(out)) for p in paths]
        summary["experiments"][name] = {
            "title": exp.title,
            "section": exp.section,
            "presets": per_preset,
            "checks": [c.as_dict() for c in checks],
            "figures": figures[name],
        }
        reports[name] = exp.report(per_preset, settings)
    summary["wall_time_s"] = time.perf_counter() - start
    (out / "results.json").write_text(json.dumps(summary, indent=2, default=_json_default))
    write_report(out / "report.md", summary, reports, EXPERIMENTS)
    return summary


def _write_data(job: Job, result: Any, directory: Path, settings: Settings) -> None:
    if isinstance(result, Recording):
        result.to_csv(directory / f"{job.key}.csv", every=settings.csv_every)
    else:
        (directory / f"{job.key}.json").write_text(json.dumps(result, indent=1, default=_json_default))


def _json_default(value: Any) -> Any:
    if hasattr(value, "tolist"):
        return value.tolist()
    raise TypeError(f"not JSON-serialisable: {type(value).__name__}")
