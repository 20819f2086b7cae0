"""The compiled tick allocates nothing on the heap: its sources built with Eigen's
``EIGEN_RUNTIME_NO_MALLOC`` (``tests/cpp/``), every task law, the limits, contact torques and both of
W's factorisations run with heap allocation forbidden around each ``GHCTick::compute``.

The check builds against the Pinocchio headers and libraries of the installed ``pin`` wheel, with
the compile definitions of ``CMakeLists.txt`` (read from it, so the two cannot drift apart).
"""

import re
import shutil
import subprocess
import sysconfig
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np
import pytest

from ghc_gym.robots import get_robot

ROOT = Path(__file__).resolve().parents[1]
CHECK = ROOT / "tests" / "cpp"
ENGINE_SOURCES = (
    "ghc_tick.cpp",
    "task_terms.cpp",
    "projectors.cpp",
    "symmetric_eigen.cpp",
    "dual_active_set.cpp",
    "dynamics.cpp",
)


def cmake_definitions() -> list[str]:
    """The engine's compile definitions, as ``CMakeLists.txt`` gives them."""
    text = (ROOT / "CMakeLists.txt").read_text()
    block = re.search(r"target_compile_definitions\(_engine PRIVATE(.*?)\)", text, re.S)
    assert block, "CMakeLists.txt has no target_compile_definitions for _engine"
    return block.group(1).split()


def cmeel_prefix() -> Path:
    """The ``cmeel.prefix`` folder of the installed wheels (Pinocchio, Eigen, boost)."""
    prefix = Path(sysconfig.get_paths()["purelib"]) / "cmeel.prefix"
    assert (prefix / "include" / "pinocchio" / "multibody.hpp").exists(), f"no Pinocchio headers in {prefix}"
    return prefix


@pytest.fixture(scope="module")
def no_malloc_tick(tmp_path_factory) -> Path:
    """The check program, compiled (about a minute on two cores)."""
    compiler = shutil.which("g++") or shutil.which("c++")
    assert compiler, "the allocation check needs a C++ compiler (g++)"
    out = tmp_path_factory.mktemp("no_malloc")
    prefix = cmeel_prefix()
    flags = [
        "-std=c++17",
        "-O1",
        "-include",
        str(CHECK / "no_malloc_config.hpp"),
        *(f"-D{d}" for d in cmake_definitions()),
        "-isystem",
        str(prefix / "include"),
        "-isystem",
        str(prefix / "include" / "eigen3"),
        "-I",
        str(ROOT / "cpp"),
    ]
    sources = [ROOT / "cpp" / name for name in ENGINE_SOURCES] + [CHECK / "no_malloc_tick.cpp"]

    def compile_one(source: Path) -> Path:
        obj = out / (source.stem + ".o")
        subprocess.run([compiler, *flags, "-c", str(source), "-o", str(obj)], check=True, capture_output=True)
        return obj

    with ThreadPoolExecutor(max_workers=2) as pool:
        objects = list(pool.map(compile_one, sources))
    exe = out / "no_malloc_tick"
    lib = prefix / "lib"
    subprocess.run(
        [
            compiler,
            "-o",
            str(exe),
            *map(str, objects),
            f"-L{lib}",
            "-lpinocchio_default",
            "-lboost_serialization",
            f"-Wl,-rpath,{lib}",
        ],
        check=True,
        capture_output=True,
    )
    return exe


@pytest.mark.parametrize("preset", ["paper", "real"])
def test_the_tick_makes_no_heap_allocation(no_malloc_tick, tmp_path, preset):
    spec = get_robot("kuka_lwr4")
    model = spec.robot_model(preset, frames=("ee",))
    limits = spec.limits(preset)
    n = model.model.nv
    (tmp_path / "model.txt").write_text(model.model.saveToString())
    lines = [str(tmp_path / "model.txt"), str(model.model.getFrameId("ee"))]
    for values in (limits.q_min, limits.q_max, limits.v_max, limits.tau_max, limits.braking_acceleration):
        lines.append(" ".join(repr(float(x)) for x in np.broadcast_to(values, (n,))))
    (tmp_path / "input.txt").write_text("\n".join(lines) + "\n")
    ticks = 600
    run = subprocess.run(
        [str(no_malloc_tick), str(tmp_path / "input.txt"), str(ticks), "0"], capture_output=True, text=True
    )
    assert run.returncode == 0, f"the tick allocated (or an Eigen assertion failed):\n{run.stderr[-2000:]}"
    words = run.stdout.split()
    counts = dict(zip(words[::2], map(int, words[1::2]), strict=True))
    assert counts["ticks"] == ticks
    # What the ticks covered: both factorisations of W, active limits, contact torques, and most
    # ticks optimal (a random state past v_max can leave a torque excess, which is reported).
    assert counts["cholesky"] > 0 and counts["singular"] >= ticks // 7
    assert counts["active"] > ticks // 10
    assert counts["contact"] == ticks // 2
    assert counts["optimal"] > ticks // 2


def test_the_check_would_catch_an_allocation(tmp_path):
    """The check's build does fail on an Eigen heap allocation made while they are forbidden."""
    compiler = shutil.which("g++") or shutil.which("c++")
    source = tmp_path / "allocates.cpp"
    source.write_text(
        "#include <Eigen/Dense>\n"
        "int main() {\n"
        "  Eigen::internal::set_is_malloc_allowed(false);\n"
        "  try { Eigen::VectorXd x = Eigen::VectorXd::Ones(64); return x.size() == 64 ? 3 : 4; }\n"
        "  catch (const std::runtime_error&) { return 0; }\n"
        "}\n"
    )
    exe = tmp_path / "allocates"
    prefix = cmeel_prefix()
    subprocess.run(
        [
            compiler,
            "-std=c++17",
            "-include",
            str(CHECK / "no_malloc_config.hpp"),
            "-isystem",
            str(prefix / "include" / "eigen3"),
            str(source),
            "-o",
            str(exe),
        ],
        check=True,
        capture_output=True,
    )
    assert subprocess.run([str(exe)]).returncode == 0
