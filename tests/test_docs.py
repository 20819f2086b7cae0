"""The documentation: nothing of the former README is lost, the env pages are what the code would
generate, the pages' examples run, and the README's links point at pages that exist."""

from __future__ import annotations

import importlib.util
import re
from pathlib import Path

import pytest
import yaml

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs"

#: Every heading of the README before the documentation site (its ``#`` headings and its bold
#: paragraph heads), and the page that now holds it as a heading.
FORMER_README = {
    "ghc_gym": "index.md",
    "Quick start": "getting-started.md",
    "The controller": "controller/index.md",
    "Priorities": "controller/index.md",
    "Controllers": "controller/index.md",
    "Engines": "controller/index.md",
    "Tasks": "controller/index.md",
    "Architecture": "controller/extending.md",
    "Adding a task": "controller/extending.md",
    "Adding an action layer": "controller/extending.md",
    "Environments": "envs/index.md",
    "Versions": "envs/index.md",
    "Common arguments": "envs/index.md",
    "Direct actions and real-robot conditions": "envs/direct-actions.md",
    "What acting through priorities buys: a pilot": "envs/direct-actions.md",
    "Scripted schedules and discrete actions": "envs/index.md",
    "Reliability": "reliability.md",
    "Rendering": "envs/index.md",
    "Learning hierarchies (RL)": "learning/index.md",
    "Training goes through rl-baselines3-zoo": "learning/index.md",
    "Evaluation": "learning/index.md",
    "Statistics": "learning/index.md",
    "CMA-ES over priority profiles": "learning/index.md",
    "Constant non-strict priorities": "learning/index.md",
    "Results of the learning set-ups": "learning/index.md",
    "First results": "learning/index.md",
    "Learning curves": "learning/index.md",
    "Training on a cluster": "learning/cluster.md",
    "Throughput on this machine": "learning/cluster.md",
    "Many runs: `ghc-gym sweep`": "learning/cluster.md",
    "Reproducing the paper": "reproducing.md",
    "Performance": "performance.md",
    "This version against the one before it": "performance.md",
    "Robots and presets": "robots.md",
    "Figures reached": "reproducing.md",
    "Development": "development.md",
    "License": "development.md",
}


def _headings(path: Path) -> set[str]:
    return {m.group(1).strip() for m in re.finditer(r"^#{1,6}\s+(.+?)\s*$", path.read_text(), re.M)}


@pytest.mark.parametrize(("heading", "page"), sorted(FORMER_README.items()))
def test_every_former_readme_heading_has_a_page(heading: str, page: str) -> None:
    assert heading in _headings(DOCS / page), f"{heading!r} is not a heading of docs/{page}"


def _nav_files(nav: list) -> list[str]:
    out = []
    for item in nav:
        for value in item.values() if isinstance(item, dict) else [item]:
            out += _nav_files(value) if isinstance(value, list) else [value]
    return out


def test_the_site_lists_every_page_and_every_page_exists() -> None:
    config = yaml.safe_load((ROOT / "mkdocs.yml").read_text())
    listed = set(_nav_files(config["nav"]))
    pages = {str(p.relative_to(DOCS)) for p in DOCS.rglob("*.md") if "scripts" not in p.parts}
    assert listed == pages
    # one page per env family, each named in the nav
    assert {p for p in listed if p.startswith("envs/Kuka")} == {
        f"envs/{name}.md"
        for name in ("KukaPrioritySwitch", "KukaLemniscate", "KukaForce", "KukaObstacle", "KukaCrossing")
    }


def _load_script(name: str):
    spec = importlib.util.spec_from_file_location(name, DOCS / "scripts" / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_the_env_pages_are_what_the_code_generates() -> None:
    assert _load_script("env_pages").main(["--check"]) == 0, "run python docs/scripts/env_pages.py"


def test_every_env_page_shows_an_animation_of_at_most_about_a_megabyte() -> None:
    for page in sorted((DOCS / "envs").glob("Kuka*.md")):
        gifs = re.findall(r"\]\(\.\./assets/envs/([\w-]+\.gif)\)", page.read_text())
        assert gifs, f"{page.name} has no animation (MUJOCO_GL=egl python docs/scripts/env_gifs.py)"
        for gif in gifs:
            path = DOCS / "assets" / "envs" / gif
            assert path.is_file() and path.stat().st_size < 1.1e6, gif
            assert path.read_bytes()[:6] in (b"GIF87a", b"GIF89a")


def test_the_readme_is_a_front_page_whose_links_exist() -> None:
    text = (ROOT / "README.md").read_text()
    assert len(text.splitlines()) <= 200
    links = re.findall(r"\]\(([^)#\s]+)(?:#[^)]*)?\)", text)
    assert len(links) >= 15
    for link in links:
        if not link.startswith("http"):
            assert (ROOT / link).exists(), f"README links to {link}, which does not exist"


def test_the_pages_relative_links_exist() -> None:
    for page in DOCS.rglob("*.md"):
        for link in re.findall(r"\]\(([^)#\s]+)(?:#[^)]*)?\)", page.read_text()):
            if not link.startswith("http"):
                assert (page.parent / link).resolve().exists(), f"{page.relative_to(ROOT)} links to {link}"


def test_the_getting_started_env_example_runs_and_the_rule_reaches() -> None:
    text = (DOCS / "getting-started.md").read_text()
    code = re.search(r"## A first env\n\n```python\n(.*?)```", text, re.S).group(1)
    scope: dict = {}
    exec(code, scope)
    # 20 s of the tuned rule: the end effector ends within 10 cm of its target
    assert scope["info"]["task_errors"]["ee"] < 0.1 and scope["total"] > -1000
