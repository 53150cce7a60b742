"""Where numba keeps surfopt's compiled kernels: beside their sources, part of the install.

``make`` compiles every kernel a conversion uses once, at install time
(``python -m surfopt.warmup``), into numba's in-tree cache: the ``__pycache__`` folders of
``surfopt/engine`` and ``surfopt/optimize/ega``. Numba would look there only when
``NUMBA_CACHE_DIR`` is unset; set, it sends every cached function to that folder, so a user
with a cache folder of their own (or a new, empty one) would compile the whole engine again on
their first conversion, 50-100 s (issue 12). :func:`install` puts a locator ahead of numba's
own that keeps surfopt's kernels in the package's ``__pycache__`` whatever ``NUMBA_CACHE_DIR``
says, as Python keeps a package's ``.pyc`` files. It steps aside, and numba's usual order
applies, when that folder is not writable (a read-only site-packages) or when
``NUMBA_CACHE_LOCATOR_CLASSES`` chooses the locators. Other packages' functions are not
affected.

A cached kernel is reused only for the same sources, the same numba and Python, and the same
CPU, so a stale or foreign entry is recompiled, never run. Numba stamps a kernel with its own
file only, while a kernel compiles in the kernels it calls from other files (``ops`` calls
``topology``'s), so an edited ``topology.py`` left ``ops.py``'s cached kernels running the
old code; here every surfopt kernel is stamped with all of surfopt's kernel sources
(:func:`sources_stamp`), so an edit anywhere among them recompiles them all.
"""

from __future__ import annotations

import os

from numba.core import caching

#: The package's root folder: functions defined below it are surfopt's kernels.
PACKAGE_ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def kernel_sources(root: str = PACKAGE_ROOT, engine: str = "engine") -> list[str]:
    """The ``.py`` files below ``root`` that import numba (a line starting ``from numba`` or
    ``import numba``), and every ``.py`` file of the ``engine`` folder (its kernels freeze
    the constants of ``engine/state.py`` and the like into their code), sorted."""
    out = []
    kernels = os.path.join(root, engine)
    for folder, _, files in os.walk(root):
        for name in files:
            if name.endswith(".py"):
                path = os.path.join(folder, name)
                if os.path.commonpath([path, kernels]) == kernels:
                    out.append(path)
                    continue
                with open(path, encoding="utf-8", errors="replace") as f:
                    if any(line.startswith(("from numba", "import numba")) for line in f):
                        out.append(path)
    return sorted(out)


def sources_stamp(paths) -> tuple:
    """(newest modification time, total size, count) of ``paths``: it changes when any of
    them is edited, added or removed."""
    stats = [os.stat(p) for p in paths]
    return (max((s.st_mtime for s in stats), default=0.0), sum(s.st_size for s in stats),
            len(stats))  # fmt: skip


_STAMP = None


class PackageCacheLocator(caching.InTreeCacheLocator):
    """numba's in-tree locator, for source files inside :data:`PACKAGE_ROOT` only, stamped
    with all of the package's kernel sources (see the module docstring)."""

    @classmethod
    def from_function(cls, py_func, py_file):
        path = os.path.abspath(py_file)
        if os.path.commonpath([path, PACKAGE_ROOT]) != PACKAGE_ROOT:
            return None
        return super().from_function(py_func, py_file)

    def get_source_stamp(self):
        global _STAMP
        if _STAMP is None:  # once a process: the sources do not change under a running one
            _STAMP = sources_stamp(kernel_sources())
        return _STAMP


def install() -> None:
    """Put :class:`PackageCacheLocator` first in numba's locator order (idempotent; a numba
    without that list keeps its own order).

    Runs when this module is imported, which ``surfopt.engine`` does before any kernel module:
    numba picks a function's locator when its decorator enables the cache.
    """
    impl = getattr(caching, "CacheImpl", None) or getattr(caching, "_CacheImpl", None)
    order = getattr(impl, "_locator_classes", None)
    if order is not None and PackageCacheLocator not in order:
        order.insert(0, PackageCacheLocator)


install()
