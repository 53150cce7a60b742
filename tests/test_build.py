"""The compiled engine as a user gets it: built ahead of time, checked in a debug build, and
installable from a wheel into a venv with no build tools."""

from __future__ import annotations

import importlib
import os
import shutil
import subprocess
import sys
import sysconfig
import venv

import numpy as np
import pytest

from surfopt import engine
from surfopt.engine import _raster
from surfopt.grid import GridSurface

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
DEBUG_RUN = os.environ.get("SURFOPT_EXPECT_DEBUG_BUILD") == "1"


def test_every_kernel_module_is_a_compiled_extension():
    suffix = sysconfig.get_config_var("EXT_SUFFIX")
    for name in engine.build_info()["modules"]:
        mod = importlib.import_module(name)
        assert mod.__file__.endswith(suffix), mod.__file__


def test_a_conversion_imports_no_jit_compiler():
    code = (
        "import sys, numpy as np, surfopt\n"
        "from surfopt.grid import GridSurface\n"
        "z = np.add.outer(np.sin(np.arange(30.0) / 4), np.cos(np.arange(40.0) / 5))\n"
        "s = GridSurface.from_array(z)\n"
        "r = surfopt.optimize(s, 40, seed=0, max_evaluations=2000)\n"
        "surfopt.optimize(s, 40, method='greedy')\n"
        "print(sorted(m for m in ('numba', 'llvmlite') if m in sys.modules))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"


def test_the_build_reports_its_checks():
    assert engine.build_info()["debug_checks"] is DEBUG_RUN


@pytest.mark.skipif(not DEBUG_RUN, reason="the debug build (make test-debug) checks bounds")
def test_debug_build_turns_an_out_of_range_index_into_an_error():
    s = GridSurface.from_array(np.arange(20.0).reshape(4, 5))
    vr = np.array([0, 0, 3], np.int64)
    vc = np.array([0, 4, 0], np.int64)
    bad = np.array([[0, 1, 7]], np.int64)  # vertex 7 does not exist
    seen = []
    old = sys.unraisablehook
    sys.unraisablehook = seen.append
    try:
        try:
            _raster.rasterize(s.z, s.valid, vr, vc, s.z[vr, vc], bad, np.zeros((1, 3), bool),
                              np.zeros(1), np.zeros((0, 0)))  # fmt: skip
        except IndexError:
            seen.append("raised")
    finally:
        sys.unraisablehook = old
    assert seen, "an index past the vertex arrays went unnoticed"
    assert "raised" in seen or any(isinstance(u.exc_value, IndexError) for u in seen)


@pytest.mark.slow
@pytest.mark.skipif(DEBUG_RUN, reason="built once, in the main run")
def test_wheel_installs_and_converts_without_build_tools(tmp_path):
    """``python -m build`` makes an sdist and a wheel (from the sdist); the wheel installs
    into a fresh venv that has no Cython, meson, ninja or compiler, and converts a file with
    the kernels it carries."""
    dist = tmp_path / "dist"
    tools = os.path.dirname(sys.executable)  # meson, ninja and cython of the test's venv
    build_env = {**os.environ, "PATH": tools + os.pathsep + os.environ.get("PATH", "")}
    subprocess.run(
        [sys.executable, "-m", "build", "--no-isolation", "--outdir", str(dist), ROOT],
        check=True, capture_output=True, cwd=tmp_path, env=build_env,
    )  # fmt: skip
    wheels = list(dist.glob("surfopt-*.whl"))
    assert len(wheels) == 1 and list(dist.glob("surfopt-*.tar.gz"))
    env_dir = tmp_path / "venv"
    venv.EnvBuilder(with_pip=True).create(env_dir)
    py = env_dir / "bin" / "python"
    # The wheel alone, beside just the packages a .npy -> PLY conversion imports (the full
    # dependency set, open3d and dask among them, would triple the test's time for nothing it
    # checks); no build tools at all.
    subprocess.run([py, "-m", "pip", "install", "-q", "--no-deps", str(wheels[0])], check=True)
    subprocess.run(
        [py, "-m", "pip", "install", "-q", "numpy", "scipy", "trimesh", "click"],
        check=True, capture_output=True,
    )  # fmt: skip
    tools = subprocess.run(
        [py, "-c", "import importlib.util as u; "
         "print([m for m in ('Cython', 'mesonpy', 'numba') if u.find_spec(m)])"],
        capture_output=True, text=True, check=True,
    ).stdout.strip()  # fmt: skip
    assert tools == "[]"
    src = tmp_path / "dem.npy"
    np.save(src, np.add.outer(np.sin(np.arange(60.0) / 7), np.cos(np.arange(50.0) / 6)))
    out = tmp_path / "dem.ply"
    env = {"PATH": str(env_dir / "bin"), "HOME": str(tmp_path), "CC": "false"}
    run = subprocess.run(
        [env_dir / "bin" / "surfopt", "convert", str(src), "-o", str(out), "-n", "60",
         "--method", "greedy"],
        capture_output=True, text=True, env=env, cwd=tmp_path,
    )  # fmt: skip
    assert run.returncode == 0, run.stderr
    assert out.read_bytes().startswith(b"ply")
    assert shutil.which("cc", path=env["PATH"]) is None
