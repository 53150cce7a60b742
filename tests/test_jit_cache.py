"""surfopt's kernels cache beside their sources whatever NUMBA_CACHE_DIR says (issue 12's
cold start); other packages' functions still follow numba's own rules."""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap

import surfopt
from surfopt.engine import jit_cache, raster

PROBE = textwrap.dedent(
    """
    import sys
    import numpy as np
    sys.path.insert(0, sys.argv[1])
    import surfopt
    from surfopt.engine import raster
    import other_module
    print(raster.rasterize._cache._cache_path)
    print(other_module.f._cache._cache_path)
    print(other_module.f(1.0))
    z = np.arange(12.0).reshape(3, 4) ** 2
    print(surfopt.sse(surfopt.GridSurface.from_array(z), [[0, 0], [0, 3], [2, 0], [2, 3]]))
    """
)


def test_kernels_cache_in_the_package_and_others_in_numba_cache_dir(tmp_path):
    user = tmp_path / "numba-cache"
    mod = tmp_path / "mods"
    mod.mkdir()
    (mod / "other_module.py").write_text(
        "from numba import njit\n\n\n@njit(cache=True)\ndef f(x):\n    return x + 1\n"
    )
    env = {**os.environ, "NUMBA_CACHE_DIR": str(user)}
    out = subprocess.run(
        [sys.executable, "-c", PROBE, str(mod)], env=env, capture_output=True, text=True,
        check=True, timeout=600,
    )  # fmt: skip
    ours, theirs, f1, sse = out.stdout.split("\n")[:4]
    assert ours == os.path.join(os.path.dirname(raster.__file__), "__pycache__")
    assert os.path.commonpath([theirs, str(user)]) == str(user)
    assert float(f1) == 2.0
    # The kernels ran: z = k^2 (k = 4 r + c) is curved, so two triangles leave an SSE > 0.
    assert 0 < float(sse) < float("inf")
    # The user's folder holds the other module's cache only, nothing of surfopt's.
    cached = [p.name for p in user.rglob("*.nbi")]
    assert cached and all(name.startswith("other_module.") for name in cached)


def test_locator_ignores_files_outside_the_package(tmp_path):
    src = tmp_path / "elsewhere.py"
    src.write_text("def g():\n    return 0\n")
    ns: dict = {}
    exec(compile(src.read_text(), str(src), "exec"), ns)
    assert jit_cache.PackageCacheLocator.from_function(ns["g"], str(src)) is None
    inside = jit_cache.PackageCacheLocator.from_function(raster.rasterize.py_func, raster.__file__)
    assert inside is not None
    assert inside.get_cache_path() == os.path.join(os.path.dirname(raster.__file__), "__pycache__")
    assert jit_cache.PACKAGE_ROOT == os.path.dirname(os.path.abspath(surfopt.__file__))
