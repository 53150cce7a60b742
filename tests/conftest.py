import numpy as np
import pytest


@pytest.fixture(scope="session")
def jacksboro():
    """The real DEM matplotlib ships: (344, 403) int16 elevations."""
    from matplotlib import cbook

    with np.load(cbook.get_sample_data("jacksboro_fault_dem.npz", asfileobj=False)) as d:
        return d["elevation"].copy()


@pytest.fixture(scope="session")
def jacksboro_png(tmp_path_factory, jacksboro):
    """Jacksboro saved as a 16-bit grey PNG (elevations are positive metres)."""
    import imageio.v3 as iio

    path = tmp_path_factory.mktemp("dem") / "jacksboro.png"
    assert jacksboro.min() >= 0
    iio.imwrite(path, jacksboro.astype(np.uint16))
    return path


def random_surface(rng, H, W, holes=False):
    z = rng.normal(size=(H, W)).cumsum(0).cumsum(1) / 10 + rng.normal(size=(H, W))
    if holes:
        z[rng.random((H, W)) < 0.1] = np.nan
    return z


def random_selection(rng, valid, n, corners=True):
    H, W = valid.shape
    flat = np.flatnonzero(valid)
    pick = rng.choice(flat, size=n, replace=False)
    v = np.c_[pick // W, pick % W]
    if corners:
        v = np.unique(np.concatenate([[[0, 0], [0, W - 1], [H - 1, 0], [H - 1, W - 1]], v]), axis=0)
    return v
