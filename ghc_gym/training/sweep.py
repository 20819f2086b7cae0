"""``ghc-gym sweep``: the training runs of a results table as Ray Tune trials.

One YAML file lists the runs (env set-ups x algorithms x seeds); every run is one Tune trial, an
ordinary ``ghc-gym train`` in a process of its own with its BLAS and OpenMP pools pinned to one
thread and as many CPUs reserved as it runs processes (``n_envs`` of its hyperparameters, or the
entry's ``cpus``). Ray schedules the trials on the local machine, or on a running cluster with
``address``. A trial that finishes writes ``trial.json`` in its folder; a sweep started again runs
only the trials without one (an interrupted trial starts over), so adding a seed to the file and
running it again trains only that seed. Finished runs are copied into ``collect`` in the zoo's
layout (``<collect>/<algo>/<EnvName>_s<seed>/``, under ``<collect>/<name>/`` for a named entry), which
``agents/scripts/evaluate.sh`` and ``agents/scripts/collect.sh`` read.

The file::

    log_folder: agents/logs/sweep     # one folder per trial (required)
    collect: agents/logs/v2           # where finished runs are copied (optional)
    eval_freq: 25000                  # evaluation during training (optional)
    eval_episodes: 5
    runs:
      - algo: ppo
        env: [ghc_gym/KukaObstacle-v2, ghc_gym/KukaCrossing-v1]
        seeds: [0, 1, 2, 3, 4]
      - algo: sac
        env: ghc_gym/KukaObstacle-v2
        seeds: [0, 1, 2]
        total_timesteps: 100000
      - algo: ppo                     # a variant: its own name, its own folders
        name: transition-0.3
        env: ghc_gym/KukaObstacle-v2
        env_kwargs: {transition_time: 0.3}

An entry's keys: ``algo`` and ``env`` (required), ``seeds`` (default ``[0]``), ``name``,
``env_kwargs``, ``hyperparams`` (overrides of the hyperparameter file), ``conf_file``,
``total_timesteps``, ``max_episode_steps``, ``n_envs``, ``cpus``. On a cluster ``log_folder`` (and
``collect``) must be a path that every node sees (a shared file system), as Ray Tune's storage
requires.
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import os
import shutil
import signal
import socket
import subprocess
import sys
import time
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

from ghc_gym.machine import THREAD_VARIABLES
from ghc_gym.training.config import ALGOS, default_conf_file, env_name, load_hyperparams
from ghc_gym.training.zoo import ZOO_ALGOS, zoo_env_name

__all__ = [
    "SWEEP_KEYS",
    "RUN_KEYS",
    "TRIAL_FILE",
    "Sweep",
    "SweepTrial",
    "add_sweep_arguments",
    "collect_trial",
    "load_sweep",
    "run",
    "run_sweep",
    "trial_status",
]

#: The keys of a sweep file and of one of its ``runs`` entries.
SWEEP_KEYS = ("log_folder", "collect", "eval_freq", "eval_episodes", "runs")
RUN_KEYS = (
    "algo",
    "env",
    "seeds",
    "name",
    "env_kwargs",
    "hyperparams",
    "conf_file",
    "total_timesteps",
    "max_episode_steps",
    "n_envs",
    "cpus",
)
#: The file a finished trial writes in its folder.
TRIAL_FILE = "trial.json"


@dataclass(frozen=True)
class SweepTrial:
    """One training run of a sweep: what ``ghc-gym train`` is asked to do, and where."""

    name: str
    algo: str
    env_id: str
    seed: int
    variant: str | None = None
    env_kwargs: dict[str, Any] = field(default_factory=dict)
    hyperparams: dict[str, Any] = field(default_factory=dict)
    conf_file: str | None = None
    total_timesteps: int | None = None
    max_episode_steps: int | None = None
    n_envs: int | None = None
    cpus: int = 1

    def command(self, log_folder: str | Path, eval_freq: int, eval_episodes: int) -> list[str]:
        """The ``ghc-gym train`` command line of this trial (run with this Python)."""
        cmd = [sys.executable, "-m", "ghc_gym.cli", "train", "--algo", self.algo, "--env", self.env_id]
        cmd += ["--seed", str(self.seed), "--log-folder", str(log_folder), "--no-progress"]
        cmd += ["--eval-freq", str(eval_freq), "--eval-episodes", str(eval_episodes)]
        if self.env_kwargs:
            cmd += ["--env-kwargs", json.dumps(self.env_kwargs)]
        if self.hyperparams:
            cmd += ["--hyperparams", *(f"{k}={json.dumps(v)}" for k, v in self.hyperparams.items())]
        for flag, value in (
            ("--conf-file", self.conf_file),
            ("--total-timesteps", self.total_timesteps),
            ("--max-episode-steps", self.max_episode_steps),
            ("--n-envs", self.n_envs),
        ):
            if value is not None:
                cmd += [flag, str(value)]
        return cmd


@dataclass(frozen=True)
class Sweep:
    """A parsed sweep file: its trials and where they go."""

    log_folder: Path
    trials: tuple[SweepTrial, ...]
    collect: Path | None = None
    eval_freq: int = 25000
    eval_episodes: int = 5

    def trial_dir(self, trial: SweepTrial) -> Path:
        """The folder of ``trial`` (its ``ghc-gym train --log-folder``)."""
        return self.log_folder / trial.name


def _check_keys(what: str, mapping: Any, allowed: Sequence[str]) -> None:
    if not isinstance(mapping, Mapping):
        raise ValueError(f"{what} must be a mapping, got {mapping!r}")
    unknown = sorted(set(mapping) - set(allowed))
    if unknown:
        raise ValueError(f"{what}: unknown keys {unknown}; allowed: {', '.join(allowed)}")


def _positive(what: str, value: Any, *, allow_zero: bool = False) -> int | None:
    if value is None:
        return None
    if isinstance(value, bool) or not isinstance(value, int | float) or int(value) != value:
        raise ValueError(f"{what} must be an integer, got {value!r}")
    if value < (0 if allow_zero else 1):
        raise ValueError(f"{what} must be {'>= 0' if allow_zero else 'positive'}, got {value!r}")
    return int(value)


def _cpus(algo: str, env_id: str, n_envs: int | None, conf_file: str | None) -> int:
    """The processes a run starts: its vector envs (or CMA-ES workers), at least one."""
    if n_envs is not None:
        return max(1, n_envs)
    path = Path(conf_file) if conf_file else default_conf_file(algo)
    return max(1, int(load_hyperparams(path, env_id).get("n_envs", 1)))


def _entry_trials(index: int, entry: Any, base: Path) -> list[SweepTrial]:
    what = f"runs[{index}]"
    _check_keys(what, entry, RUN_KEYS)
    for key in ("algo", "env"):
        if key not in entry:
            raise ValueError(f"{what}: {key!r} is required")
    algo = entry["algo"]
    if algo not in ALGOS:
        raise ValueError(f"{what}: algo must be one of {', '.join(ALGOS)}, got {algo!r}")
    envs = [entry["env"]] if isinstance(entry["env"], str) else entry["env"]
    if not isinstance(envs, list) or not envs or not all(isinstance(e, str) for e in envs):
        raise ValueError(f"{what}: env must be an env id or a list of them, got {entry['env']!r}")
    seeds = entry.get("seeds", [0])
    seeds = [seeds] if isinstance(seeds, int) and not isinstance(seeds, bool) else seeds
    if not isinstance(seeds, list) or not seeds:
        raise ValueError(f"{what}: seeds must be a list of integers, got {seeds!r}")
    seeds = [_positive(f"{what}: seed", s, allow_zero=True) for s in seeds]
    variant = entry.get("name")
    if variant is not None and (not isinstance(variant, str) or not variant or "/" in variant):
        raise ValueError(f"{what}: name must be a non-empty string without '/', got {variant!r}")
    for key in ("env_kwargs", "hyperparams"):
        if not isinstance(entry.get(key, {}), Mapping):
            raise ValueError(f"{what}: {key} must be a mapping, got {entry[key]!r}")
    conf_file = entry.get("conf_file")
    if conf_file is not None and not Path(conf_file).is_absolute():
        conf_file = str(base / conf_file)
    n_envs = _positive(f"{what}: n_envs", entry.get("n_envs"))
    cpus = _positive(f"{what}: cpus", entry.get("cpus"))
    trials = []
    for env_id in envs:
        for seed in seeds:
            parts = [algo, zoo_env_name(env_id)] + ([variant] if variant else []) + [f"s{seed}"]
            trials.append(
                SweepTrial(
                    name="_".join(parts),
                    algo=algo,
                    env_id=env_id,
                    seed=seed,
                    variant=variant,
                    env_kwargs=dict(entry.get("env_kwargs") or {}),
                    hyperparams=dict(entry.get("hyperparams") or {}),
                    conf_file=conf_file,
                    total_timesteps=_positive(f"{what}: total_timesteps", entry.get("total_timesteps")),
                    max_episode_steps=_positive(f"{what}: max_episode_steps", entry.get("max_episode_steps")),
                    n_envs=n_envs,
                    cpus=cpus or _cpus(algo, env_id, n_envs, conf_file),
                )
            )
    return trials


def load_sweep(path: str | Path) -> Sweep:
    """Read and check a sweep file (see the module docstring); relative paths are from the cwd.

    Raises:
        FileNotFoundError: no such file.
        ValueError: an unknown key, a missing one, a wrong value, or two runs with one name.
    """
    import yaml

    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"sweep file {path} not found")
    spec = yaml.safe_load(path.read_text())
    _check_keys(f"sweep file {path}", spec, SWEEP_KEYS)
    if "log_folder" not in spec or not isinstance(spec["log_folder"], str):
        raise ValueError(f"sweep file {path}: log_folder (a folder path) is required")
    runs = spec.get("runs")
    if not isinstance(runs, list) or not runs:
        raise ValueError(f"sweep file {path}: runs must be a non-empty list of entries")
    base = Path.cwd()
    trials = [t for i, entry in enumerate(runs) for t in _entry_trials(i, entry, base)]
    names = [t.name for t in trials]
    repeated = sorted({n for n in names if names.count(n) > 1})
    if repeated:
        raise ValueError(f"sweep file {path}: runs repeat {repeated}; give variants a 'name'")
    collect = spec.get("collect")
    if collect is not None and not isinstance(collect, str):
        raise ValueError(f"sweep file {path}: collect must be a folder path, got {collect!r}")
    return Sweep(
        log_folder=Path(os.path.abspath(base / spec["log_folder"])),
        trials=tuple(trials),
        collect=Path(os.path.abspath(base / collect)) if collect else None,
        eval_freq=_positive("eval_freq", spec.get("eval_freq", 25000), allow_zero=True),
        eval_episodes=_positive("eval_episodes", spec.get("eval_episodes", 5)),
    )


def trial_status(sweep: Sweep, trial: SweepTrial) -> dict[str, Any] | None:
    """The record of a finished trial (its ``trial.json``), or None if it has not finished."""
    path = sweep.trial_dir(trial) / TRIAL_FILE
    if not path.is_file():
        return None
    record = json.loads(path.read_text())
    return record if record.get("status") == "finished" else None


def _run_name(trial: SweepTrial) -> str:
    """The env part of the trial's run folder: the zoo's ``ghc_gym-<Id>`` or CMA-ES's ``<Id>``."""
    return zoo_env_name(trial.env_id) if trial.algo in ZOO_ALGOS else env_name(trial.env_id)


def _run_dir(trial_dir: Path, trial: SweepTrial) -> Path:
    """The run folder ``ghc-gym train`` wrote under ``trial_dir``."""
    folder = trial_dir / trial.algo
    name = _run_name(trial)
    runs = sorted(p for p in folder.glob(f"{name}_*") if p.is_dir())
    if len(runs) != 1:
        raise RuntimeError(f"expected one run folder under {folder}, found {[p.name for p in runs]}")
    return runs[0]


def _child_setup(niceness: int) -> Any:
    """What the training process does before it starts (Linux; elsewhere as much as it can)."""

    def setup() -> None:  # pragma: no cover - runs in the child before exec
        # SIGTERM when the trial's worker dies (a cancelled trial or a stopped sweep)
        try:
            import ctypes

            ctypes.CDLL("libc.so.6").prctl(1, signal.SIGTERM)  # PR_SET_PDEATHSIG
        except OSError:
            pass
        # Ray runs its workers at a lower priority; the training is the trial's work, so it runs at
        # the sweep's own priority where the system allows it
        try:
            os.setpriority(os.PRIO_PROCESS, 0, niceness)
        except OSError:
            pass

    return setup


def execute_trial(config: dict[str, Any]) -> dict[str, Any]:
    """Run one trial (in whatever process calls it): train, then write ``trial.json``.

    Args:
        config: ``trial`` (a :class:`SweepTrial` as a dict), ``trial_dir``, ``eval_freq``,
            ``eval_episodes``, ``cwd`` (the sweep's working directory), ``niceness`` (the sweep's).

    Raises:
        RuntimeError: the training failed (the message names its log and last line).
    """
    trial = SweepTrial(**config["trial"])
    trial_dir = Path(config["trial_dir"])
    if trial_dir.exists():  # an interrupted attempt: start over
        shutil.rmtree(trial_dir)
    trial_dir.mkdir(parents=True)
    cmd = trial.command(trial_dir, config["eval_freq"], config["eval_episodes"])
    env = {**os.environ, **dict.fromkeys(THREAD_VARIABLES, "1")}
    cwd = config.get("cwd") if config.get("cwd") and Path(config["cwd"]).is_dir() else None
    start = time.time()
    log = trial_dir / "train.log"
    with log.open("w") as out:
        code = subprocess.call(
            cmd,
            stdout=out,
            stderr=subprocess.STDOUT,
            env=env,
            cwd=cwd,
            preexec_fn=_child_setup(int(config.get("niceness", 0))),
        )
    if code != 0:
        lines = [line for line in log.read_text().splitlines() if line.strip()]
        raise RuntimeError(
            f"{trial.name}: ghc-gym train exited with {code}: {lines[-1] if lines else ''} ({log})"
        )
    record = {
        "status": "finished",
        "trial": asdict(trial),
        "run_dir": str(_run_dir(trial_dir, trial).relative_to(trial_dir)),
        "command": ["ghc-gym", *cmd[3:]],
        "wall_time_s": round(time.time() - start, 1),
        "finished": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
        "node": socket.gethostname(),
        "cpus": trial.cpus,
    }
    (trial_dir / TRIAL_FILE).write_text(json.dumps(record, indent=1))
    return record


def _tune_trainable(config: dict[str, Any]) -> None:  # pragma: no cover - runs in Ray's workers
    from ray import tune

    record = execute_trial(config["trial_config"])
    tune.report({"wall_time_s": record["wall_time_s"], "finished": 1})


def collect_trial(sweep: Sweep, trial: SweepTrial) -> Path | None:
    """Copy a finished trial's run into ``sweep.collect`` (zoo layout); return the copy's folder.

    A copy that holds the trial's record already is left as it is (nothing is copied twice).
    """
    record = trial_status(sweep, trial)
    if sweep.collect is None or record is None:
        return None
    src = sweep.trial_dir(trial) / record["run_dir"]
    base = sweep.collect / trial.variant if trial.variant else sweep.collect
    dst = base / trial.algo / f"{_run_name(trial)}_s{trial.seed}"
    copied = dst / TRIAL_FILE
    if copied.is_file() and json.loads(copied.read_text()) == record:
        return dst
    if dst.exists():
        shutil.rmtree(dst)
    shutil.copytree(src, dst)
    shutil.copy2(sweep.trial_dir(trial) / TRIAL_FILE, dst / TRIAL_FILE)
    return dst


def run_sweep(
    sweep: Sweep,
    *,
    address: str | None = None,
    max_trials: int | None = None,
    max_concurrent: int | None = None,
    num_cpus: int | None = None,
    verbose: int = 1,
) -> list[str]:
    """Run the sweep's unfinished trials as Ray Tune trials; return the names of those that failed.

    Args:
        sweep: from :func:`load_sweep`.
        address: a running Ray cluster (``auto`` or ``host:port``); None starts a local one.
        max_trials: run at most this many of the unfinished trials (the rest on the next call).
        max_concurrent: at most this many trials at once (default: as the CPUs allow).
        num_cpus: the CPUs of the local Ray instance (default: all; not with ``address``).
        verbose: Tune's verbosity (0 silent, 1 status, 2 per trial).
    """
    pending = [t for t in sweep.trials if trial_status(sweep, t) is None]
    done = len(sweep.trials) - len(pending)
    if max_trials is not None:
        pending = pending[:max_trials]
    print(f"sweep: {done} of {len(sweep.trials)} trials finished; running {len(pending)}")
    failed: list[str] = []
    if pending:
        failed = _tune(sweep, pending, address, max_concurrent, num_cpus, verbose)
    for trial in sweep.trials:
        path = collect_trial(sweep, trial)
        if path is not None and verbose:
            print(f"sweep: {trial.name} -> {path}")
    return failed


def _tune(
    sweep: Sweep,
    pending: list[SweepTrial],
    address: str | None,
    max_concurrent: int | None,
    num_cpus: int | None,
    verbose: int,
) -> list[str]:
    import ray
    from ray import tune

    os.environ.setdefault("RAY_USAGE_STATS_ENABLED", "0")
    started = not ray.is_initialized()
    if started:
        ray.init(address=address, num_cpus=num_cpus, include_dashboard=False, log_to_driver=verbose > 1)
    try:
        cpus = max(t.cpus for t in pending)
        available = int(ray.cluster_resources().get("CPU", 0))
        if cpus > available:
            raise ValueError(f"a trial reserves {cpus} CPUs but the Ray cluster has {available}")
        configs = [
            {
                "trial": asdict(t),
                "trial_dir": str(sweep.trial_dir(t)),
                "eval_freq": sweep.eval_freq,
                "eval_episodes": sweep.eval_episodes,
                "cwd": str(Path.cwd()),
                "niceness": os.getpriority(os.PRIO_PROCESS, 0),
            }
            for t in pending
        ]
        trainable = tune.with_resources(
            _tune_trainable,
            lambda config: tune.PlacementGroupFactory([{"CPU": config["trial_config"]["trial"]["cpus"]}]),
        )
        tuner = tune.Tuner(
            trainable,
            param_space={"trial_config": tune.grid_search(configs)},
            tune_config=tune.TuneConfig(
                max_concurrent_trials=max_concurrent,
                trial_name_creator=lambda t: t.config["trial_config"]["trial"]["name"],
                trial_dirname_creator=lambda t: t.config["trial_config"]["trial"]["name"],
            ),
            run_config=tune.RunConfig(
                name=time.strftime("sweep-%Y%m%d-%H%M%S"),
                storage_path=str(sweep.log_folder / "_tune"),
                verbose=verbose,
                failure_config=tune.FailureConfig(max_failures=0),
            ),
        )
        results = tuner.fit()
        return [r.config["trial_config"]["trial"]["name"] for r in results if r.error is not None]
    finally:
        if started:
            ray.shutdown()


def add_sweep_arguments(parser: argparse.ArgumentParser) -> argparse.ArgumentParser:
    """Add the options of ``ghc-gym sweep`` to ``parser``."""
    parser.add_argument("file", help="the sweep file (YAML)")
    parser.add_argument("--address", default=None, help="a running Ray cluster (default: start a local one)")
    parser.add_argument(
        "--max-trials", type=int, default=None, help="run at most this many unfinished trials"
    )
    parser.add_argument(
        "--max-concurrent", type=int, default=None, help="trials at once (default: as the CPUs allow)"
    )
    parser.add_argument(
        "--num-cpus", type=int, default=None, help="CPUs of the local Ray instance (default: all)"
    )
    parser.add_argument("--list", action="store_true", help="list the trials and their state; run nothing")
    parser.add_argument(
        "-v", "--verbose", type=int, default=1, help="0 silent, 1 status (default), 2 per trial"
    )
    return parser


def run(args: argparse.Namespace) -> int:
    """Run ``ghc-gym sweep`` from parsed arguments (see :func:`add_sweep_arguments`)."""
    for name in ("max_trials", "max_concurrent", "num_cpus"):
        if getattr(args, name) is not None and getattr(args, name) < 1:
            raise ValueError(f"--{name.replace('_', '-')} must be positive, got {getattr(args, name)}")
    if args.address is not None and args.num_cpus is not None:
        raise ValueError("--num-cpus sizes a local Ray instance; a cluster joined with --address has its own")
    sweep = load_sweep(args.file)
    if args.list:
        for trial in sweep.trials:
            record = trial_status(sweep, trial)
            state = f"finished in {record['wall_time_s']:.0f} s" if record else "to run"
            print(f"{trial.name}  cpus={trial.cpus}  {state}")
        return 0
    if importlib.util.find_spec("ray") is None or importlib.util.find_spec("ray.tune") is None:
        raise SystemExit("ghc-gym sweep: needs Ray Tune: pip install -e '.[tune]'")
    failed = run_sweep(
        sweep,
        address=args.address,
        max_trials=args.max_trials,
        max_concurrent=args.max_concurrent,
        num_cpus=args.num_cpus,
        verbose=args.verbose,
    )
    if failed:
        print(
            f"ghc-gym sweep: {len(failed)} trials failed: {', '.join(failed)} (see their train.log)",
            file=sys.stderr,
        )
        return 1
    return 0
