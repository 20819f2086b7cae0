"""Run configuration: hyperparameter files in rl-baselines3-zoo's format, parsed safely.

A hyperparameter file (``ghc_gym/hyperparams/<algo>.yml``, shipped in the package) maps env ids
(or ``default``) to the settings of a run: ``n_envs``, ``n_timesteps``, ``policy``,
``normalize``, ``env_kwargs``, ``env_wrapper``, ``policy_kwargs`` and the algorithm's own
arguments. Everything is plain YAML
(``yaml.safe_load``): unlike the zoo, strings are never evaluated as Python, so ``policy_kwargs``
and ``normalize`` must be YAML mappings (the zoo accepts those too).
"""

from __future__ import annotations

import copy
import importlib
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import gymnasium as gym

__all__ = [
    "ALGOS",
    "default_conf_file",
    "env_name",
    "load_hyperparams",
    "make_wrapper",
    "parse_kwargs",
    "parse_overrides",
]

#: Algorithms of ``ghc-gym train``.
ALGOS = ("ppo", "sac", "td3", "dqn", "cmaes")

#: Keys of a hyperparameter entry that configure the run, not the algorithm's constructor.
RUN_KEYS = ("n_envs", "n_timesteps", "normalize", "env_kwargs", "env_wrapper", "frame_stack", "callback")


def _yaml():
    try:
        import yaml
    except ImportError as exc:  # pragma: no cover - depends on the install
        raise ImportError('configuration files need PyYAML: pip install "ghc-gym[train]"') from exc
    return yaml


def parse_kwargs(text: str | Path | None) -> dict[str, Any]:
    """Keyword arguments from a YAML or JSON string, or from a file holding one.

    Args:
        text: ``"{targets: paper, phase_duration: 4}"``, ``'{"targets": "paper"}'``, a path to a
            ``.yml``/``.json`` file, or None / empty for no arguments.

    Raises:
        ValueError: the text is not a mapping.
    """
    if text is None or (isinstance(text, str) and not text.strip()):
        return {}
    path = Path(text)
    try:
        is_file = path.is_file()
    except OSError:  # a long string is not a path
        is_file = False
    source = path.read_text() if is_file else str(text)
    value = _yaml().safe_load(source)
    if value is None:
        return {}
    if not isinstance(value, dict):
        raise ValueError(f"expected a mapping of keyword arguments, got {value!r}")
    return value


def parse_overrides(items: Sequence[str] | None) -> dict[str, Any]:
    """Hyperparameter overrides ``key=value`` or ``key:value``, values parsed as YAML."""
    out: dict[str, Any] = {}
    for item in items or ():
        sep = min((i for i in (item.find("="), item.find(":")) if i > 0), default=-1)
        if sep < 0:
            raise ValueError(f"hyperparameter overrides look like key=value, got {item!r}")
        out[item[:sep].strip()] = _yaml().safe_load(item[sep + 1 :])
    return out


#: The hyperparameter files shipped in the package.
HYPERPARAMS_DIR = Path(__file__).resolve().parents[1] / "hyperparams"


def default_conf_file(algo: str) -> Path:
    """The shipped hyperparameter file of ``algo``: ``ghc_gym/hyperparams/<algo>.yml``."""
    return HYPERPARAMS_DIR / f"{algo}.yml"


def load_hyperparams(conf_file: str | Path, env_id: str) -> dict[str, Any]:
    """The entry of ``env_id`` (else ``default``) of a hyperparameter file (a deep copy).

    Raises:
        FileNotFoundError: no such file.
        KeyError: neither ``env_id`` nor ``default`` is in it.
    """
    path = Path(conf_file)
    if not path.is_file():
        raise FileNotFoundError(f"hyperparameter file {path} not found")
    table = _yaml().safe_load(path.read_text()) or {}
    if env_id in table:
        return copy.deepcopy(dict(table[env_id]))
    if "default" in table:
        return copy.deepcopy(dict(table["default"]))
    raise KeyError(f"{path} has no entry for {env_id!r} and no 'default' entry")


def env_name(env_id: str) -> str:
    """A file-name friendly env name: ``ghc_gym/KukaObstacle-v1`` -> ``KukaObstacle-v1``."""
    return env_id.split("/")[-1].split(":")[-1]


def _import(name: str) -> Any:
    module, _, attr = name.rpartition(".")
    if not module:
        raise ValueError(f"expected a dotted name module.Class, got {name!r}")
    return getattr(importlib.import_module(module), attr)


def make_wrapper(spec: Any) -> Callable[[gym.Env], gym.Env] | None:
    """A function wrapping an env as the zoo's ``env_wrapper`` entry says.

    Args:
        spec: None, ``"module.Class"``, ``{"module.Class": {kwargs}}`` or a list of those
            (applied in order).
    """
    if spec is None:
        return None
    items = spec if isinstance(spec, list) else [spec]
    wrappers: list[tuple[Any, dict[str, Any]]] = []
    for item in items:
        if isinstance(item, str):
            wrappers.append((_import(item), {}))
        elif isinstance(item, dict) and len(item) == 1:
            ((name, kwargs),) = item.items()
            wrappers.append((_import(name), dict(kwargs or {})))
        else:
            raise ValueError(
                f"env_wrapper entries are 'module.Class' or {{'module.Class': kwargs}}, got {item!r}"
            )

    def wrap(env: gym.Env) -> gym.Env:
        for cls, kwargs in wrappers:
            env = cls(env, **kwargs)
        return env

    return wrap
