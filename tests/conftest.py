import functools
import os
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")  # offscreen rendering; OSMesa also works (see README)

import numpy as np  # noqa: E402
import pytest  # noqa: E402
from hypothesis import settings  # noqa: E402

settings.register_profile("ci", max_examples=60, deadline=None, derandomize=True)
settings.register_profile("dev", max_examples=30, deadline=None)
settings.load_profile("ci")


def pytest_report_header(config):
    """Which ghc_gym the tests import: the installed wheel, or the sources of an editable install."""
    import ghc_gym

    return f"ghc_gym {ghc_gym.__version__} from {Path(ghc_gym.__file__).parent}"


@pytest.fixture
def rng():
    return np.random.default_rng(12345)


@functools.cache
def opengl_unavailable() -> str:
    """Why MuJoCo cannot render offscreen here ("" when it can)."""
    import mujoco

    try:
        renderer = mujoco.Renderer(mujoco.MjModel.from_xml_string("<mujoco/>"), 8, 8)
        renderer.close()
    except Exception as exc:  # noqa: BLE001 - any GL initialisation error means no backend
        backend = os.environ.get("MUJOCO_GL")
        return f"no OpenGL backend for MUJOCO_GL={backend!r} ({exc}); set MUJOCO_GL=egl or osmesa"
    return ""


@pytest.fixture
def opengl():
    """Skip a rendering test where no OpenGL backend is present, except under CI (CI=true fails it)."""
    reason = opengl_unavailable()
    if reason:
        if os.environ.get("CI", "").lower() == "true":
            pytest.fail(f"CI=true runs the rendering tests: {reason}")
        pytest.skip(reason)
