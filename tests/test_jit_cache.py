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


def test_every_kernel_is_stamped_with_all_kernel_sources(tmp_path):
    """A kernel compiles in the kernels it calls from other files, so its cache entry must
    go stale when any of them changes: the stamp covers every file that uses numba."""
    (tmp_path / "a.py").write_text("from numba import njit\n")
    (tmp_path / "sub").mkdir()
    (tmp_path / "sub" / "b.py").write_text("import numba\n")
    (tmp_path / "plain.py").write_text('"""Not numba code."""\nx = 1\n')
    (tmp_path / "engine").mkdir()
    (tmp_path / "engine" / "consts.py").write_text("NV = 0\n")
    found = jit_cache.kernel_sources(str(tmp_path))
    want = [tmp_path / "a.py", tmp_path / "engine" / "consts.py", tmp_path / "sub" / "b.py"]
    assert found == sorted(map(str, want))
    s0 = jit_cache.sources_stamp(found)
    (tmp_path / "sub" / "b.py").write_text("import numba  # edited\n")
    assert jit_cache.sources_stamp(found) != s0
    s1 = jit_cache.sources_stamp(found)
    os.utime(found[0], (1e9, 2e9))  # a newer time alone also counts
    assert jit_cache.sources_stamp(found) != s1
    assert jit_cache.sources_stamp(found[:1]) != jit_cache.sources_stamp(found)
    # The package's kernels: their stamp is the package's, whichever file they live in.
    ours = jit_cache.kernel_sources()
    assert raster.__file__ in ours and os.path.abspath(jit_cache.__file__) in ours
    want = jit_cache.sources_stamp(ours)
    for mod in (raster, jit_cache):
        f = raster.rasterize.py_func
        loc = jit_cache.PackageCacheLocator.from_function(f, mod.__file__)
        assert loc.get_source_stamp() == want
