"""The benchmark inputs, loaded one way: the real surfaces we install and the paper's function.

Each entry is ``(name, GridSurface, n)`` with n = 1 % of the valid points (160 for the paper's
30 x 30 function).
"""

from __future__ import annotations

import os

import numpy as np

from surfopt.grid import GridSurface


def jacksboro() -> GridSurface:
    """Matplotlib's Jacksboro fault DEM, 344 x 403."""
    from matplotlib import cbook

    with np.load(cbook.get_sample_data("jacksboro_fault_dem.npz", asfileobj=False)) as d:
        return GridSurface.from_array(d["elevation"].astype(np.float64))


def motorcycle() -> GridSurface:
    """scikit-image's Middlebury motorcycle disparity map, 500 x 741 (+inf marks no data)."""
    import skimage

    path = os.path.join(os.path.dirname(skimage.__file__), "data", "motorcycle_disp.npz")
    with np.load(path) as d:
        return GridSurface.from_array(d[d.files[0]].astype(np.float64))


def paper_function() -> GridSurface:
    """The paper's f(x, y) = -0.5 x exp(-(x^2 + y^2)) on a 30 x 30 grid."""
    x = np.linspace(-2.5, 2.5, 30)
    X, Y = np.meshgrid(x, x)
    return GridSurface.from_array(-0.5 * X * np.exp(-(X**2 + Y**2)))


def real_surfaces() -> list:
    """Jacksboro, motorcycle and the paper's function with their benchmark n."""
    out = [
        (name, s, s.n_valid // 100)
        for name, s in (("jacksboro", jacksboro()), ("motorcycle", motorcycle()))
    ]
    out.append(("paper f(x,y)", paper_function(), 160))
    return out
