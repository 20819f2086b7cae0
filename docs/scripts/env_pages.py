"""Write the documentation's page of every environment (``docs/envs/<Name>.md``) from the code.

Each page is generated, not written by hand: the registered versions, the tasks, the observation
layout, the action layers, the reward terms, the rule and the arguments come from the env classes,
their registration and their docstrings, so a page cannot drift from the code (``--check`` fails
when a committed page differs; the tests run it). The animations are made by
``docs/scripts/env_gifs.py``.

Example::

    python docs/scripts/env_pages.py            # write the pages
    python docs/scripts/env_pages.py --check    # exit 1 if a page is out of date
"""

from __future__ import annotations

import argparse
import importlib
import inspect
import json
import re
import sys
import warnings
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
PAGES = ROOT / "docs" / "envs"
GIFS = ROOT / "docs" / "assets" / "envs"
TUNED_RULES = ROOT / "agents" / "results" / "v2" / "rules" / "tuned_rules.json"
#: The docstring sections whose content the page replaces by a table generated from the code.
TABLE_SECTIONS = ("Observation", "Action")


def _md(text: str) -> str:
    """ReStructuredText inline markup of the docstrings as Markdown."""
    text = re.sub(r":(?:class|mod|meth|func|data|attr):`~[\w.]*\.(\w+)`", r"`\1`", text)
    text = re.sub(r":(?:class|mod|meth|func|data|attr):`([\w.]+)`", r"`\1`", text)
    text = text.replace("``", "`")
    return text


def _sections(doc: str) -> tuple[str, dict[str, str]]:
    """A class docstring's first line and its ``**Name.**`` sections (paragraphs joined)."""
    lines = inspect.cleandoc(doc).splitlines()
    lead = lines[0].strip()
    paragraphs = "\n".join(lines[1:]).strip().split("\n\n")
    sections: dict[str, list[str]] = {}
    current = None
    for par in paragraphs:
        m = re.match(r"^\*\*(.+?)\*\*\s*(.*)$", par, flags=re.S)
        if m:
            current = m.group(1).strip().rstrip(".").strip()
            sections[current] = [m.group(2).strip()] if m.group(2).strip() else []
        elif current is not None:
            sections[current].append(par.strip())
    out = {}
    for name, pars in sections.items():
        kept = [p for p in pars if not p.lstrip().startswith("=")]  # rst tables: replaced
        out[name] = "\n\n".join(" ".join(line.strip() for line in p.splitlines()) for p in kept)
    return lead, out


def _table(header: list[str], rows: list[list[str]]) -> str:
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(cell.replace("|", "\\|") for cell in row) + " |" for row in rows]
    return "\n".join(lines)


def _value(v: object) -> str:
    return f"`{v!r}`" if not isinstance(v, str) else f'`"{v}"`'


def _families() -> dict[type, list]:
    """The env classes and their registered specs, in registration order."""
    import gymnasium as gym

    import ghc_gym  # noqa: F401

    out: dict[type, list] = {}
    for env_id, spec in gym.registry.items():
        if env_id.startswith("ghc_gym/"):
            module, name = spec.entry_point.split(":")
            cls = getattr(importlib.import_module(module), name)
            out.setdefault(cls, []).append(spec)
    return out


def _page_name(specs: list) -> str:
    return specs[0].id.split("/")[1].rsplit("-v", 1)[0]


def _current(specs: list):
    """The spec to describe: the newest version of the shortest name (the learning set-up)."""
    base = min(len(s.id.rsplit("-v", 1)[0]) for s in specs)
    same = [s for s in specs if len(s.id.rsplit("-v", 1)[0]) == base]
    return max(same, key=lambda s: int(s.id.rsplit("-v", 1)[1]))


def _versions(specs: list) -> str:
    import gymnasium as gym

    rows = []
    for spec in specs:
        env = gym.make(spec.id)
        u = env.unwrapped
        rate = f"{1 / u.sim.dt:.0f} Hz / {1 / u.dt:.0f} Hz"
        kwargs = ", ".join(f"`{k}={v!r}`" for k, v in spec.kwargs.items()) or "(the class defaults)"
        rows.append(
            [
                f"`{spec.id}`",
                kwargs,
                f"{spec.max_episode_steps} ({spec.max_episode_steps * u.dt:g} s)",
                rate,
                f"`{env.action_space}`",
                str(env.observation_space.shape[0]),
            ]
        )
        env.close()
    return _table(
        ["id", "registered arguments", "episode", "control / decision rate", "action", "observation"], rows
    )


def _tasks(u) -> str:
    deletable = set(getattr(u, "_deletable", ()) or ())
    rows = []
    for i, task in enumerate(u.tasks):
        rows.append(
            [
                str(i + 1),
                f"`{task.name}`",
                f"`{type(task).__name__}`",
                str(task.dim),
                "yes" if i in deletable else "no",
            ]
        )
    return _table(["alpha index", "task", "class", "rows", "deletable"], rows)


def _observation(u) -> str:
    rows = [[i, f"`{name}`", _md(entry), unit] for i, name, entry, unit in u.observation_layout.rows()]
    return _table(["index", "name", "entry", "unit"], rows)


def _layers(spec) -> str:
    import gymnasium as gym

    from ghc_gym.envs.layers import ACTION_LAYERS

    rows = []
    for name, layer in ACTION_LAYERS.items():
        kwargs = {} if name == spec.kwargs.get("action", "priorities") else {"action": name}
        if "transition_time" in spec.kwargs and "transition_time" not in layer.option_defaults:
            kwargs["transition_time"] = None
        try:
            env = gym.make(spec.id, **kwargs)
        except (TypeError, ValueError) as exc:
            rows.append([f"`{name}`", "", f"not with this env: {exc}"])
            continue
        what = _md((layer.__doc__ or "").strip().splitlines()[0].split(": ", 1)[-1])
        mark = " (registered)" if name == spec.kwargs.get("action", "priorities") else ""
        rows.append([f"`{name}`{mark}", f"`{env.action_space}`", what])
        env.close()
    return _table(["`action=`", f"space on `{spec.id}`", "what the action is"], rows)


def _choices(u) -> str:
    labels = list(u.action_layer.labels()) if hasattr(u.action_layer, "labels") else []
    if not labels:
        return ""
    return _table(["action", "hierarchy commanded"], [[str(k), f"`{h}`"] for k, h in enumerate(labels)])


def _reward_terms(spec) -> str:
    import gymnasium as gym

    env = gym.make(spec.id)
    env.reset(seed=0)
    _, _, _, _, info = env.step(env.action_space.sample())
    env.close()
    rows = [[f"`{k}`"] for k in info["reward_terms"]]
    return _table([f'`info["reward_terms"]` keys on `{spec.id}`'], rows)


def _rule(cls, spec) -> str:
    doc = inspect.getdoc(cls.scripted_hierarchy) or ""
    first = _md(doc.split("\n\n")[0].replace("\n", " "))
    params = [
        p
        for p in inspect.signature(cls.scripted_hierarchy).parameters.values()
        if p.name not in ("self", "observation")
    ]
    text = f"`env.unwrapped.scripted_hierarchy(obs)`: {first}"
    if params:
        text += " Parameters: " + ", ".join(f"`{p.name}` (default {_value(p.default)})" for p in params) + "."
    tuned = json.loads(TUNED_RULES.read_text()) if TUNED_RULES.is_file() else {}
    for env_id, rule in tuned.items():
        if env_id.split("/")[1].rsplit("-v", 1)[0] == spec.id.split("/")[1].rsplit("-v", 1)[0]:
            if rule.get("parameter"):
                text += (
                    f" Tuned on selection seeds for `{env_id}`: `{rule['parameter']}={rule['value']}` "
                    f"(`--policy {rule['spec']}`; IQM {rule['selection_iqm']:.1f} on seeds "
                    f"{rule['seeds'][0]}-{rule['seeds'][-1]})."
                )
    return text


def _arguments(cls, spec) -> str:
    from ghc_gym.envs.base import GHCEnv

    own = [p for p in inspect.signature(cls.__init__).parameters.values() if p.kind is p.KEYWORD_ONLY]
    common = [p for p in inspect.signature(GHCEnv.__init__).parameters.values() if p.kind is p.KEYWORD_ONLY]
    rows = []
    for p in own + [c for c in common if c.name not in {o.name for o in own}]:
        registered = _value(spec.kwargs[p.name]) if p.name in spec.kwargs else ""
        where = "this env" if p in own else "common"
        rows.append([f"`{p.name}`", _value(p.default), registered, where])
    return _table(["argument", "default", f"`{spec.id}`", "of"], rows)


def page(cls, specs: list) -> str:
    """The Markdown page of one env class."""
    import gymnasium as gym

    name = _page_name(specs)
    spec = _current(specs)
    lead, sections = _sections(cls.__doc__ or "")
    env = gym.make(spec.id)
    u = env.unwrapped
    parts = [f"# {name}", "", _md(lead), ""]
    gifs = sorted(GIFS.glob(f"{name}-*.gif"))
    for gif in gifs:
        who = gif.stem.split("-", 2)[-1].replace("-", " ")
        parts += [f"![{name}: {who}](../assets/envs/{gif.name})", ""]
    if gifs:
        parts += [
            "*The animations: the first 10 s of a held-out episode (seed 1000) of "
            + ", ".join(f"`{g.stem}`" for g in gifs)
            + "; made by `python docs/scripts/env_gifs.py`.*",
            "",
        ]
    parts += [
        "<!-- Generated by docs/scripts/env_pages.py from the code and docstrings; do not edit. -->",
        "",
        "## Versions",
        "",
        _versions(specs),
        "",
        _md(sections.get("Version history", "")),
        "",
    ]
    for title in ("Scene", "Targets"):
        if title in sections:
            parts += [f"## {title}", "", _md(sections[title]), ""]
    parts += ["## Tasks", "", _tasks(u), "", _md(sections.get("Tasks", "")), ""]
    parts += ["## Reward", "", _md(sections.get("Reward", "")), "", _reward_terms(spec), ""]
    rule = sections.get("A good schedule") or sections.get("The rule") or ""
    parts += ["## The rule", "", _md(rule), "", _rule(cls, spec), ""]
    parts += [f"## Observation (`{spec.id}`)", "", _observation(u), ""]
    parts += ["## Action layers", "", _layers(spec), ""]
    choices = _choices(u)
    if choices:
        parts += [f"The registered layer's choices on `{spec.id}`:", "", choices, ""]
    if "Action" in sections and sections["Action"]:
        parts += ["The priority layers' action " + _md(sections["Action"]), ""]
    for title in ("Episode end",):
        if title in sections:
            parts += [f"## {title}", "", _md(sections[title]), ""]
    parts += ["## Arguments", "", _md(sections.get("Arguments", "")), "", _arguments(cls, spec), ""]
    parts += [
        "The common arguments are described under [Environments](index.md#common-arguments); the "
        "real-robot conditions (`mass_mismatch`, `joint_damping`, `joint_friction`, `tip_mass`, "
        "`q_noise`, `v_noise`, `delay`) under [Direct actions](direct-actions.md).",
        "",
    ]
    for title, text in sections.items():
        if title not in {
            "Version history",
            "Scene",
            "Targets",
            "Tasks",
            "Reward",
            "A good schedule",
            "The rule",
            "Episode end",
            "Arguments",
            *TABLE_SECTIONS,
        }:
            parts += [f"## {title}", "", _md(text), ""]
    env.close()
    return re.sub(r"\n{3,}", "\n\n", "\n".join(parts)).rstrip() + "\n"


def pages() -> dict[Path, str]:
    """Every env page, by path."""
    import gymnasium  # noqa: F401 - it sets its own warning filters on import

    warnings.simplefilter("ignore", DeprecationWarning)  # the -v1 ids are made on purpose
    return {PAGES / f"{_page_name(specs)}.md": page(cls, specs) for cls, specs in _families().items()}


def main(argv: list[str] | None = None) -> int:
    """Write the pages (or, with ``--check``, compare them); the exit status is 1 if one differs."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--check", action="store_true", help="compare with the committed pages; write nothing"
    )
    args = parser.parse_args(argv)
    stale = []
    for path, text in pages().items():
        if args.check:
            if not path.is_file() or path.read_text() != text:
                stale.append(path.relative_to(ROOT))
        else:
            path.parent.mkdir(parents=True, exist_ok=True)
            path.write_text(text)
            print(f"wrote {path.relative_to(ROOT)}")
    if stale:
        print(
            f"out of date (run python docs/scripts/env_pages.py): {[str(p) for p in stale]}", file=sys.stderr
        )
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
