r"""The jerk of a hierarchy policy's switches, per pair of hierarchies.

A policy in the hierarchy layer switches from one strict order to another; how much that moves the
arm depends on which tasks change rank. For each policy, this plays seeded episodes and counts,
per switch pair ``from -> to``, the switches per episode and the joint jerk per switch (the switch
step and the step after it, in which the motion the switch started still settles, unless that
step switches again), and the share of the episode's jerk that falls in those steps (each step
counted once) beside the share of the steps they are.

Usage::

    python agents/switch_jerk.py --env ghc_gym/KukaObstacle-v2 --episodes 5 --seed 500 \
        --policy "sb3:agents/results/v2/runs/ppo/ghc_gym-KukaObstacle-v2_3" --policy scripted:near=0.2 \
        --out switch_pairs.json

Learned policies play in their run's set-up unless ``--env-kwargs`` overrides it, as in
``ghc-gym evaluate``.
"""

from __future__ import annotations

import argparse
import json
from collections import defaultdict
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from ghc_gym.machine import limit_threads
from ghc_gym.training.config import parse_kwargs
from ghc_gym.training.evaluate import make_env, run_episode
from ghc_gym.training.play_setups import policy_setups
from ghc_gym.training.policies import load_policies


def switch_pairs(env: Any, policy: Any, seeds: Sequence[int]) -> dict[str, Any]:
    """Per switch pair, the switches per episode and the jerk per switch, over ``seeds``.

    Args:
        env: an env in the hierarchy layer (wrapped as the policy needs).
        policy: anything with ``predict``; ``reset(seed)`` is called first if it has one.
        seeds: reset seeds, one episode each.

    Returns:
        ``{"pairs": [{"from", "to", "per_episode", "jerk_per_switch"}, ...] (most frequent
        first), "switches_per_episode", "jerk_per_episode", "switch_jerk_share",
        "switch_step_share"}``: the shares of the jerk and of the steps in switch steps and the
        steps after them (a policy that switches in most steps has most of its jerk there
        whatever its switches cost: compare the two shares).

    Raises:
        ValueError: the env's action layer is not the hierarchy layer.
    """
    layer = env.unwrapped.action_layer
    if layer.name != "hierarchies":
        raise ValueError(f"env: switch pairs need the hierarchy layer, not {layer.name!r}")
    count: dict[tuple[str, str], int] = defaultdict(int)
    jerk: dict[tuple[str, str], float] = defaultdict(float)
    totals = {"jerk": 0.0, "switch_jerk": 0.0, "steps": 0, "switch_steps": 0}
    env.reset(seed=seeds[0])  # the priorities at reset: the env's own, the same every episode here
    initial = _name(layer, layer.encode(layer.alpha)) if _is_order(layer) else "initial"
    episode: dict[str, Any] = {}

    def on_step(action: Any, info: dict[str, Any]) -> None:
        totals["jerk"] += info["jerk"]
        totals["steps"] += 1
        if info["switched"]:
            target = _name(layer, int(np.asarray(action).ravel()[0]))
            pair = (episode["current"], target)
            count[pair] += 1
            episode["after"], episode["current"] = pair, target
        else:  # the step after a switch still carries its motion
            pair, episode["after"] = episode["after"], None
        if pair is not None:
            jerk[pair] += info["jerk"]
            totals["switch_jerk"] += info["jerk"]
            totals["switch_steps"] += 1

    for seed in seeds:
        episode.update(current=initial, after=None)
        run_episode(env, policy, seed, on_step=on_step)
    episodes = len(seeds)
    pairs = sorted(count, key=lambda p: -count[p])
    return {
        "pairs": [
            {
                "from": a,
                "to": b,
                "per_episode": count[(a, b)] / episodes,
                "jerk_per_switch": jerk[(a, b)] / count[(a, b)],
            }
            for a, b in pairs
        ],
        "switches_per_episode": sum(count.values()) / episodes,
        "jerk_per_episode": totals["jerk"] / episodes,
        "switch_jerk_share": totals["switch_jerk"] / totals["jerk"] if totals["jerk"] > 0 else 0.0,
        "switch_step_share": totals["switch_steps"] / totals["steps"] if totals["steps"] > 0 else 0.0,
    }


def _is_order(layer: Any) -> bool:
    """Whether the layer's current priorities are one of its strict orders."""
    try:
        layer.encode(layer.alpha)
    except ValueError:
        return False
    return True


def _name(layer: Any, index: int) -> str:
    return layer.hierarchies[index]


def format_pairs(label: str, result: dict[str, Any], top: int) -> str:
    """A markdown table of one policy's ``top`` most frequent switch pairs."""
    lines = [
        f"### {label}",
        "",
        f"{result['switches_per_episode']:.1f} switches and {result['jerk_per_episode']:.0f} rad/s^2 of jerk "
        f"per episode, {100 * result['switch_jerk_share']:.0f} % of it in switch steps and the steps after "
        f"({100 * result['switch_step_share']:.0f} % of the steps)",
        "",
        "| from | to | per episode | jerk per switch [rad/s^2] |",
        "|---|---|---|---|",
    ]
    for p in result["pairs"][:top]:
        lines.append(f"| `{p['from']}` | `{p['to']}` | {p['per_episode']:.1f} | {p['jerk_per_switch']:.0f} |")
    return "\n".join(lines) + "\n"


def main(argv: Sequence[str] | None = None) -> int:
    """Command line (see the module docstring)."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--env", required=True, help="a ghc_gym env id in the hierarchy layer")
    parser.add_argument("--env-kwargs", type=parse_kwargs, default=None, help="env arguments (JSON)")
    parser.add_argument("--episodes", type=int, default=5, help="episodes per policy")
    parser.add_argument("--seed", type=int, default=500, help="the first reset seed")
    parser.add_argument("--policy", action="append", required=True, help="a policy spec (repeatable)")
    parser.add_argument("--top", type=int, default=6, help="pairs shown per policy")
    parser.add_argument("--out", type=Path, default=None, help="write the results as JSON here")
    args = parser.parse_args(argv)
    if args.episodes < 1:
        parser.error(f"--episodes must be at least 1, got {args.episodes}")
    if args.top < 1:
        parser.error(f"--top must be at least 1, got {args.top}")
    if args.seed < 0:
        parser.error(f"--seed must be at least 0, got {args.seed}")
    if len(set(args.policy)) != len(args.policy):
        parser.error("--policy: each spec once")
    limit_threads()
    seeds = list(range(args.seed, args.seed + args.episodes))
    results: dict[str, Any] = {}
    try:
        _, setups = policy_setups(args.policy, args.env, args.env_kwargs, None)
        for spec in args.policy:
            setup = setups[spec].setup
            reference = make_env(setup.env_id, setup.env_kwargs, setup.max_episode_steps)
            policies = load_policies(spec, reference)
            reference.close()
            if len(policies) != 1:
                parser.error(f"--policy {spec}: one policy per spec, this one stands for {len(policies)}")
            env = make_env(setup.env_id, setup.env_kwargs, setup.max_episode_steps)
            env = policies[0].wrap_env(env) if hasattr(policies[0], "wrap_env") else env
            results[spec] = switch_pairs(env, policies[0], seeds) | {"env_kwargs": setup.env_kwargs}
            env.close()
            print(format_pairs(spec, results[spec], args.top))
    except (ValueError, FileNotFoundError) as exc:
        parser.error(str(exc))
    if args.out is not None:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        meta = {"env_id": args.env, "env_kwargs": args.env_kwargs, "seeds": seeds, "policies": results}
        args.out.write_text(json.dumps(meta, indent=2))
        print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
