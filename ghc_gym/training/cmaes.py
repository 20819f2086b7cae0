"""CMA-ES over priority profiles: each priority parameter a sum of Gaussian RBFs of time.

Following Modugno et al. (ICRA 2016), parameter ``p`` of the env's parametrization (pairwise:
each task pair's ``alpha_ij``, then each deletable task's activation) at episode time ``t`` is

``x_p(t) = sigmoid(sum_k w_pk phi_k(t) / sum_k phi_k(t))``, ``phi_k(t) = exp(-(t - c_k)^2 / (2 s^2))``

with ``K`` centres ``c_k`` spread evenly over the episode's duration ``T`` and width
``s = T / (2 K)``. CMA-ES (the ``cma`` package) searches the ``n_params * K`` weights; the fitness
of a candidate is the env's mean return over fixed seeds. The state of the search is saved every
generation (``cmaes_state.pkl``), so a run resumes from its last generation; the best profile so
far is saved as ``best_profile.json`` and replayed by :class:`ProfilePolicy` (``cmaes:PATH``).
"""

from __future__ import annotations

import json
import pickle
import time
from concurrent.futures import ProcessPoolExecutor
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

from ghc_gym.batch_policy import BatchPolicy
from ghc_gym.machine import limit_threads

__all__ = ["CMAESSettings", "PriorityProfile", "ProfilePolicy", "run_cmaes"]


@dataclass
class CMAESSettings:
    """Settings of a CMA-ES run (the ``cmaes.yml`` entry of an env).

    Attributes:
        n_basis: RBFs per priority parameter (K).
        population: candidates per generation.
        generations: generations in total (a resumed run continues up to this number).
        episodes: episodes per candidate (seeds ``seed, seed + 1, ...``, the same for all).
        sigma0: initial step size of the weights.
        weight_bound: the weights are bounded to +-this (sigmoid of +-6 is 0.0025 / 0.9975).
    """

    n_basis: int = 5
    population: int = 12
    generations: int = 30
    episodes: int = 2
    sigma0: float = 2.0
    weight_bound: float = 6.0

    def __post_init__(self) -> None:
        for name in ("n_basis", "population", "generations", "episodes"):
            if int(getattr(self, name)) < 1:
                raise ValueError(f"{name} must be a positive integer, got {getattr(self, name)!r}")
            setattr(self, name, int(getattr(self, name)))
        if not self.sigma0 > 0 or not self.weight_bound > 0:
            raise ValueError("sigma0 and weight_bound must be positive")


@dataclass
class PriorityProfile:
    """Priority parameters over episode time as RBF weights through a sigmoid.

    Attributes:
        weights: ``(n_params, n_basis)``.
        duration: episode duration ``T`` [s] over which the centres are spread.
        labels: the names of the parameters (the env's parametrization).
    """

    weights: np.ndarray
    duration: float
    labels: list[str] = field(default_factory=list)

    def __post_init__(self) -> None:
        self.weights = np.atleast_2d(np.asarray(self.weights, dtype=float))
        if not self.duration > 0:
            raise ValueError(f"duration must be positive [s], got {self.duration!r}")

    @property
    def centers(self) -> np.ndarray:
        """RBF centres [s]."""
        k = self.weights.shape[1]
        return np.linspace(0.0, self.duration, k) if k > 1 else np.array([0.5 * self.duration])

    @property
    def width(self) -> float:
        """RBF width [s]."""
        return self.duration / (2 * self.weights.shape[1])

    def params(self, t: np.ndarray | float) -> np.ndarray:
        """Priority parameters in (0, 1) at times ``t`` [s]: ``(n_params,)`` or ``(len(t), n_params)``."""
        ts = np.atleast_1d(np.asarray(t, dtype=float))
        phi = np.exp(-0.5 * ((ts[:, None] - self.centers[None]) / self.width) ** 2)
        z = (phi @ self.weights.T) / np.maximum(phi.sum(axis=1, keepdims=True), 1e-300)
        x = 1.0 / (1.0 + np.exp(-z))
        return x[0] if np.ndim(t) == 0 else x

    def to_json(self) -> dict[str, Any]:
        """JSON-serializable form."""
        return {"weights": self.weights.tolist(), "duration": self.duration, "labels": list(self.labels)}

    @classmethod
    def from_json(cls, data: dict[str, Any]) -> PriorityProfile:
        """Inverse of :meth:`to_json`."""
        return cls(np.array(data["weights"]), float(data["duration"]), list(data.get("labels", [])))


class ProfilePolicy(BatchPolicy):
    """Replay a :class:`PriorityProfile`; the time is the observation's last entry.

    Args:
        profile: the profile.
    """

    def __init__(self, profile: PriorityProfile) -> None:
        self.profile = profile

    @classmethod
    def load(cls, path: str | Path, env: gym.Env | None = None) -> ProfilePolicy:
        """Load ``best_profile.json`` (or a CMA-ES run folder holding one).

        Raises:
            ValueError: the profile does not fit the env's action size.
        """
        path = Path(path)
        file = path / "best_profile.json" if path.is_dir() else path
        data = json.loads(file.read_text())
        profile = PriorityProfile.from_json(data["profile"] if "profile" in data else data)
        if env is not None and profile.weights.shape[0] != env.action_space.shape[0]:
            raise ValueError(
                f"the profile has {profile.weights.shape[0]} parameters, "
                f"the env's action {env.action_space.shape}"
            )
        return cls(profile)

    def act(self, observations: np.ndarray) -> np.ndarray:
        """The profile's action at each observation's time (its last entry, [s])."""
        return (2.0 * self.profile.params(observations[:, -1]) - 1.0).astype(np.float32)


# ---------------------------------------------------------------------------- search
_WORKER: dict[str, Any] = {}


def _make_env(env_id: str, env_kwargs: dict[str, Any], max_episode_steps: int | None) -> gym.Env:
    import ghc_gym  # noqa: F401  (registers the envs in workers)

    kwargs = dict(env_kwargs)
    if max_episode_steps:
        kwargs["max_episode_steps"] = int(max_episode_steps)
    return gym.make(env_id, **kwargs)


def _init_worker(env_id: str, env_kwargs: dict[str, Any], max_episode_steps: int | None) -> None:
    limit_threads()
    _WORKER["env"] = _make_env(env_id, env_kwargs, max_episode_steps)


def episode_return(env: gym.Env, profile: PriorityProfile, seed: int) -> tuple[float, int]:
    """Return and length of one episode of ``profile`` from ``env.reset(seed=seed)``."""
    policy = ProfilePolicy(profile)
    obs, _ = env.reset(seed=seed)
    total, steps = 0.0, 0
    while True:
        action, _ = policy.predict(obs)
        obs, reward, terminated, truncated, _ = env.step(action)
        total += float(reward)
        steps += 1
        if terminated or truncated:
            return total, steps


def _job(args: tuple[np.ndarray, float, list[str], int]) -> tuple[float, int]:
    weights, duration, labels, seed = args
    return episode_return(_WORKER["env"], PriorityProfile(weights, duration, labels), seed)


def run_cmaes(
    env_id: str,
    env_kwargs: dict[str, Any],
    run_dir: Path,
    settings: CMAESSettings,
    seed: int = 0,
    n_workers: int = 1,
    max_episode_steps: int | None = None,
    total_timesteps: int | None = None,
    verbose: int = 1,
) -> dict[str, Any]:
    """Run (or resume) CMA-ES over priority profiles.

    Args:
        env_id: a ghc_gym env id.
        env_kwargs: its keyword arguments.
        run_dir: folder of the run: ``cmaes_state.pkl``, ``best_profile.json``,
            ``evaluations.npz`` (per generation: env steps so far, the per-episode returns of the
            generation's best candidate and their lengths), ``progress.csv``.
        settings: population, generations, episodes per candidate, RBFs.
        seed: CMA-ES seed; the fitness episodes use seeds ``seed .. seed + episodes - 1``.
        n_workers: processes evaluating candidates (1: in this process).
        max_episode_steps: episode length limit (None: the registered one).
        total_timesteps: stop after this many env steps too (None: no limit).
        verbose: 1 prints a line per generation.

    Returns:
        The summary also written to ``best_profile.json``.
    """
    import cma

    run_dir = Path(run_dir)
    run_dir.mkdir(parents=True, exist_ok=True)
    env = _make_env(env_id, env_kwargs, max_episode_steps)
    base = env.unwrapped
    if base.action_mode != "alpha":
        raise ValueError("CMA-ES profiles need action_mode='alpha'")
    steps_limit = max_episode_steps or env.spec.max_episode_steps
    duration = float(steps_limit * base.dt)
    labels = base.parametrization.labels()
    n_params = env.action_space.shape[0]
    dim = n_params * settings.n_basis
    state_file = run_dir / "cmaes_state.pkl"
    if state_file.is_file():
        with state_file.open("rb") as f:
            saved = pickle.load(f)
        es, history = saved["es"], saved["history"]
        if verbose:
            print(f"resuming CMA-ES from generation {len(history['timesteps'])}")
    else:
        bound = settings.weight_bound
        options = {
            "popsize": settings.population,
            "seed": int(seed) + 1,  # cma treats 0 as "random"
            "bounds": [-bound, bound],
            "verbose": -9,
        }
        es = cma.CMAEvolutionStrategy(np.zeros(dim), settings.sigma0, options)
        history = {"timesteps": [], "results": [], "ep_lengths": [], "best": None}
    seeds = [int(seed) + k for k in range(settings.episodes)]
    pool = (
        ProcessPoolExecutor(
            n_workers, initializer=_init_worker, initargs=(env_id, env_kwargs, max_episode_steps)
        )
        if n_workers > 1
        else None
    )
    if pool is None:
        _WORKER["env"] = env
    try:
        while len(history["timesteps"]) < settings.generations:
            done_steps = history["timesteps"][-1] if history["timesteps"] else 0
            if total_timesteps is not None and done_steps >= total_timesteps:
                break
            start = time.perf_counter()
            candidates = es.ask()
            jobs = [(np.reshape(c, (n_params, -1)), duration, labels, s) for c in candidates for s in seeds]
            results = list(pool.map(_job, jobs)) if pool is not None else [_job(j) for j in jobs]
            returns = np.array([r for r, _ in results]).reshape(len(candidates), len(seeds))
            lengths = np.array([n for _, n in results]).reshape(len(candidates), len(seeds))
            fitness = returns.mean(axis=1)
            es.tell(candidates, list(-fitness))
            k = int(np.argmax(fitness))
            history["timesteps"].append(done_steps + int(lengths.sum()))
            history["results"].append(returns[k].tolist())
            history["ep_lengths"].append(lengths[k].tolist())
            if history["best"] is None or fitness[k] > history["best"]["fitness"]:
                history["best"] = {
                    "fitness": float(fitness[k]),
                    "weights": np.reshape(candidates[k], (n_params, -1)).tolist(),
                    "generation": len(history["timesteps"]),
                }
            _save(run_dir, es, history, env_id, env_kwargs, duration, labels, settings, seeds)
            if verbose:
                print(
                    f"generation {len(history['timesteps']):4d}: best {fitness[k]:10.2f}, mean "
                    f"{fitness.mean():10.2f}, best so far {history['best']['fitness']:10.2f} "
                    f"({time.perf_counter() - start:.1f} s)"
                )
    finally:
        if pool is not None:
            pool.shutdown()
        env.close()
        _WORKER.clear()
    return json.loads((run_dir / "best_profile.json").read_text())


def _save(run_dir, es, history, env_id, env_kwargs, duration, labels, settings, seeds) -> None:
    tmp = run_dir / "cmaes_state.pkl.tmp"
    with tmp.open("wb") as f:
        pickle.dump({"es": es, "history": history}, f)
    tmp.replace(run_dir / "cmaes_state.pkl")
    best = history["best"]
    summary = {
        "env_id": env_id,
        "env_kwargs": env_kwargs,
        "settings": asdict(settings),
        "fitness_seeds": seeds,
        "generation": best["generation"],
        "fitness": best["fitness"],
        "profile": PriorityProfile(np.array(best["weights"]), duration, labels).to_json(),
    }
    (run_dir / "best_profile.json").write_text(json.dumps(summary, indent=2))
    np.savez(
        run_dir / "evaluations.npz",
        timesteps=np.array(history["timesteps"]),
        results=np.array(history["results"]),
        ep_lengths=np.array(history["ep_lengths"]),
    )
    rows = ["generation,timesteps,best_return,best_so_far"]
    best_so_far = -np.inf
    for g, (t, r) in enumerate(zip(history["timesteps"], history["results"], strict=True)):
        best_so_far = max(best_so_far, float(np.mean(r)))
        rows.append(f"{g + 1},{t},{np.mean(r):.6g},{best_so_far:.6g}")
    (run_dir / "progress.csv").write_text("\n".join(rows) + "\n")
