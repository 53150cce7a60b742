"""Height-image importers: formats, scaling, masks and the one-line errors."""

import imageio.v3 as iio
import numpy as np
import pytest
import tifffile

from surfopt import read_surface
from surfopt.exceptions import InputError


def test_png_8_and_16_bit(tmp_path):
    z8 = (np.arange(30).reshape(5, 6) * 8).astype(np.uint8)
    z16 = (np.arange(30).reshape(5, 6) * 2000).astype(np.uint16)
    iio.imwrite(tmp_path / "a.png", z8)
    iio.imwrite(tmp_path / "b.png", z16)
    a = read_surface(tmp_path / "a.png", z_scale=0.5)
    b = read_surface(tmp_path / "b.png")
    np.testing.assert_array_equal(a.z, z8 * 0.5)
    np.testing.assert_array_equal(b.z, z16.astype(float))
    assert a.kind == "height" and a.metadata["dtype"] == "uint8" and b.metadata["dtype"] == "uint16"


def test_grey_rgb_png_is_accepted_colour_is_not(tmp_path):
    g = (np.arange(12).reshape(3, 4) * 10).astype(np.uint8)
    iio.imwrite(tmp_path / "g.png", np.dstack([g, g, g]))
    np.testing.assert_array_equal(read_surface(tmp_path / "g.png").z, g)
    c = np.dstack([g, g + 1, g])
    iio.imwrite(tmp_path / "c.png", c)
    with pytest.raises(InputError, match="colour image"):
        read_surface(tmp_path / "c.png")


def test_tiff_integer_and_float(tmp_path):
    zi = np.arange(20, dtype=np.int32).reshape(4, 5) - 7
    zf = np.linspace(-1, 1, 20, dtype=np.float32).reshape(4, 5)
    zf[1, 2] = np.nan
    tifffile.imwrite(tmp_path / "i.tif", zi)
    tifffile.imwrite(tmp_path / "f.tiff", zf)
    np.testing.assert_array_equal(read_surface(tmp_path / "i.tif").z, zi)
    f = read_surface(tmp_path / "f.tiff")
    assert not f.valid[1, 2] and f.n_valid == 19
    np.testing.assert_allclose(f.z[f.valid], zf[f.valid].astype(float))


def test_npy_npz_nan_is_no_data_and_keys(tmp_path):
    z = np.arange(12.0).reshape(3, 4)
    z[0, 0] = np.nan
    np.save(tmp_path / "z.npy", z)
    s = read_surface(tmp_path / "z.npy", spacing="2,3", origin=(10, 20))
    assert s.n_valid == 11 and s.spacing == (2.0, 3.0) and s.origin == (10.0, 20.0)
    np.savez(tmp_path / "two.npz", a=z, b=z * 2)
    with pytest.raises(InputError, match="several arrays"):
        read_surface(tmp_path / "two.npz")
    assert read_surface(tmp_path / "two.npz", key="b").z[0, 1] == 2.0
    with pytest.raises(InputError, match="no array 'c'"):
        read_surface(tmp_path / "two.npz", key="c")
    np.savez(tmp_path / "elev.npz", elevation=z, dx=np.float64(1))
    assert read_surface(tmp_path / "elev.npz").n_valid == 11


def test_invalid_value_and_z_scale(tmp_path):
    z = np.array([[0, 1, 2], [3, 0, 5]], dtype=np.uint16)
    iio.imwrite(tmp_path / "z.png", z)
    s = read_surface(tmp_path / "z.png", invalid_value=0, z_scale=0.1, kind="height")
    assert s.n_valid == 4 and s.z[1, 2] == pytest.approx(0.5)


def test_real_dem(jacksboro_png, jacksboro):
    s = read_surface(jacksboro_png)
    assert s.shape == (344, 403) and s.n_valid == 344 * 403
    np.testing.assert_array_equal(s.z, jacksboro.astype(float))


@pytest.mark.parametrize(
    "name, content, match",
    [
        ("missing.png", None, "no such file"),
        ("empty.png", b"", "is empty"),
        ("junk.png", b"this is not a png at all", "cannot be read as a PNG"),
        ("junk.tif", b"II*\x00garbage", "cannot be read as a TIF"),
        ("junk.npy", b"\x93NUMPY garbage", "cannot be read as a NPY"),
        ("junk.npz", b"PK\x03\x04 broken zip", "cannot be read as a NPZ"),
        ("data.csv", b"1,2\n3,4\n", "unknown file type"),
    ],
)
def test_bad_files_name_the_file(tmp_path, name, content, match):
    p = tmp_path / name
    if content is not None:
        p.write_bytes(content)
    with pytest.raises(InputError, match=match) as info:
        read_surface(p)
    assert str(info.value).startswith(str(p))
    assert "\n" not in str(info.value)


def test_truncated_png(tmp_path, jacksboro):
    p = tmp_path / "t.png"
    iio.imwrite(p, jacksboro.astype(np.uint16))
    data = p.read_bytes()
    p.write_bytes(data[: len(data) // 2])
    with pytest.raises(InputError, match="cannot be read"):
        read_surface(p)


def test_bad_grids_name_the_file(tmp_path):
    cases = {
        "one.npy": np.zeros((1, 1)),
        "row.npy": np.zeros((1, 9)),
        "cube.npy": np.zeros((3, 3, 3)),
        "flat.npy": np.zeros(9),
        "nan.npy": np.full((4, 4), np.nan),
        "inf.npy": np.full((4, 4), np.inf),
    }
    for name, arr in cases.items():
        np.save(tmp_path / name, arr)
        with pytest.raises(InputError) as info:
            read_surface(tmp_path / name)
        assert str(info.value).startswith(str(tmp_path / name)), name
    with pytest.raises(InputError, match="is a folder"):
        read_surface(tmp_path)
    np.save(tmp_path / "ok.npy", np.zeros((3, 3)))
    with pytest.raises(InputError, match="spacing"):
        read_surface(tmp_path / "ok.npy", spacing="a,b")


def test_only_regular_files_are_read(tmp_path):
    """A FIFO or a link to /dev/zero is refused by name and never opened (issue 10 item 9)."""
    import os

    from surfopt.exceptions import InputError
    from surfopt.io import read_surface

    os.mkfifo(tmp_path / "pipe.npy")
    os.symlink("/dev/zero", tmp_path / "zero.png")
    for name in ("pipe.npy", "zero.png"):
        with pytest.raises(InputError, match=f"{name}: is not a regular file"):
            read_surface(tmp_path / name)


def test_key_applies_to_npz_only(tmp_path):
    from surfopt.exceptions import InputError
    from surfopt.io import read_surface

    np.save(tmp_path / "a.npy", np.zeros((4, 4)))
    with pytest.raises(InputError, match=r"a\.npy: --key 'z' names an array of an \.npz"):
        read_surface(tmp_path / "a.npy", key="z")
    np.savez(tmp_path / "b.npz", z=np.arange(16.0).reshape(4, 4), w=np.zeros((4, 4)))
    assert read_surface(tmp_path / "b.npz", key="z").z[3, 3] == 15.0
