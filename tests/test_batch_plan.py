"""``workflows/batch/plan.py``: which files are inputs (issue 10 items 5 and 9)."""

import os
import socket

import pytest

from conftest import batch_cli, small_inputs
from surfopt.exceptions import InputError
from surfopt.workflows import batch as B

ARGS = ["-n", "30", "--method", "uniform"]


def test_only_regular_files_are_inputs_and_none_is_opened(tmp_path):
    inp = small_inputs(tmp_path / "in", ["a.npy"])
    os.mkfifo(inp / "pipe.npy")
    os.symlink("/dev/zero", inp / "zero.png")
    os.symlink(inp / "gone.npy", inp / "dangling.npy")
    sock = socket.socket(socket.AF_UNIX)
    sock.bind(str(inp / "s.npy"))
    try:
        notes = []
        found = B.find_inputs(inp, notes=notes)
        assert [p.name for p in found] == ["a.npy"]
        assert sorted(n.split(":")[0].rsplit("/", 1)[-1] for n in notes) == [
            "dangling.npy",
            "pipe.npy",
            "s.npy",
            "zero.png",
        ]
        assert all("not a regular file" in n for n in notes)
        # the whole batch: used to block for ever hashing the FIFO / reading /dev/zero
        r = batch_cli(inp, "-o", tmp_path / "out", *ARGS, timeout=120)
        assert r.returncode == 0, r.stderr
        assert r.stderr.count("not a regular file") == 4 and "Traceback" not in r.stderr
        assert (tmp_path / "out" / "a.ply").is_file()
    finally:
        sock.close()


def test_an_earlier_batchs_output_folder_is_not_input(tmp_path):
    # issue 10 item 5: meshes (.ply is a scan format) of IN_DIR/meshes were converted again
    inp = small_inputs(tmp_path / "in", ["a.npy", "sub/b.npy"])
    first = B.run_batch(inp, inp / "meshes", B_options(), workers=1)
    assert first.failed == 0 and (inp / "meshes" / "a.ply").is_file()
    notes = []
    second = B.run_batch(inp, tmp_path / "out", B_options(), workers=1, warn=notes.append)
    assert sorted(r["input"] for r in second.rows) == ["a.npy", "sub/b.npy"]
    assert any("meshes: skipped, a surfopt output folder" in n for n in notes)
    with pytest.raises(InputError, match="is a surfopt output folder"):
        B.run_batch(inp / "meshes", tmp_path / "out2", B_options(), workers=1)


def test_an_output_hard_linked_to_an_input_is_refused(tmp_path):
    from surfopt.exceptions import ParameterError

    inp = small_inputs(tmp_path / "in", ["a.npy"])
    out = tmp_path / "out"
    out.mkdir()
    os.link(inp / "a.npy", out / "a.json")  # the report of a.npy would overwrite a.npy
    before = (inp / "a.npy").read_bytes()
    with pytest.raises(ParameterError, match="would overwrite the input"):
        B.run_batch(inp, out, B_options(), workers=1)
    assert (inp / "a.npy").read_bytes() == before


def B_options():
    from surfopt.workflows.convert import ConvertOptions

    return ConvertOptions(n=30, method="uniform")
