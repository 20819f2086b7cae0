"""Render the animations of the documentation's env pages (``docs/assets/envs/<Name>-<who>.gif``).

For every env page: the first 10 s of held-out episode seed 1000 of the learning set-up (the
newest version), played by the env's tuned rule and, where a trained model is committed under
``agents/results/v2/runs/``, by that policy; 320 x 240 px, one frame per decision (10 fps), one
64-colour palette. Needs an OpenGL backend (``MUJOCO_GL=egl`` or ``osmesa``); not run by CI.
Then rerun ``docs/scripts/env_pages.py``, which links what it finds.

Example::

    MUJOCO_GL=egl python docs/scripts/env_gifs.py              # every env
    MUJOCO_GL=egl python docs/scripts/env_gifs.py KukaObstacle # one
"""

from __future__ import annotations

import argparse
import json
import sys
import warnings
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
OUT = ROOT / "docs" / "assets" / "envs"
RUNS = ROOT / "agents" / "results" / "v2" / "runs" / "ppo"
TUNED = ROOT / "agents" / "results" / "v2" / "rules" / "tuned_rules.json"
SECONDS, WIDTH, HEIGHT, SEED = 10.0, 320, 240, 1000


def _policies(env_id: str) -> dict[str, str]:
    """``who -> policy spec``: the tuned rule, and the committed PPO model if there is one."""
    tuned = json.loads(TUNED.read_text()) if TUNED.is_file() else {}
    out = {"rule": tuned.get(env_id, {}).get("spec", "scripted")}
    zoo = env_id.replace("/", "-")
    models = sorted(p.parent for p in RUNS.glob(f"{zoo}_*/{zoo}.zip"))
    if models:
        out["ppo"] = f"sb3:{models[0]}"
    return out


def render(name: str, env_id: str, who: str, spec: str) -> Path:
    """Write one animation; return its path."""
    from PIL import Image

    from ghc_gym.training.evaluate import make_env, run_episode
    from ghc_gym.training.policies import load_policies

    probe = make_env(env_id, {}, None)
    steps = int(round(SECONDS / probe.unwrapped.dt))
    probe.close()
    env = make_env(env_id, {}, steps, render_mode="rgb_array", width=WIDTH, height=HEIGHT)
    (policy,) = load_policies(spec, env)
    frames: list = []
    metrics, _ = run_episode(env, policy, SEED, frames=frames)
    env.close()
    # one 64-colour palette without dithering: the floor's gradient would otherwise cost most bytes
    palette = Image.fromarray(frames[len(frames) // 2]).quantize(colors=64, dither=Image.Dither.NONE)
    images = [Image.fromarray(f).quantize(palette=palette, dither=Image.Dither.NONE) for f in frames]
    path = OUT / f"{name}-{who}.gif"
    OUT.mkdir(parents=True, exist_ok=True)
    fps = steps / SECONDS
    images[0].save(
        path, save_all=True, append_images=images[1:], duration=int(1000 / fps), loop=0, optimize=True
    )
    spec = spec.replace(str(ROOT) + "/", "")
    print(
        f"wrote {path.relative_to(ROOT)} ({path.stat().st_size / 1e6:.2f} MB, {len(images)} frames, "
        f"{spec}: return {metrics['return']:.1f} over {SECONDS:g} s)"
    )
    return path


def main(argv: list[str] | None = None) -> int:
    """Render the animations of the named envs (default: all); the exit status is 0."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("names", nargs="*", help="env page names, e.g. KukaObstacle (default: all)")
    args = parser.parse_args(argv)
    warnings.simplefilter("ignore", DeprecationWarning)
    sys.path.insert(0, str(Path(__file__).parent))
    from env_pages import _current, _families, _page_name

    for specs in _families().values():
        name = _page_name(specs)
        if args.names and name not in args.names:
            continue
        env_id = _current(specs).id
        for who, spec in _policies(env_id).items():
            render(name, env_id, who, spec)
    return 0


if __name__ == "__main__":
    sys.exit(main())
