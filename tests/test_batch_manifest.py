"""``workflows/batch/manifest.py``: a rerun trusts only what the manifest recorded, and the
manifest can only under-claim (issue 10 items 2, 3, 5 and 11)."""

import json

import numpy as np
import pytest

from conftest import small_inputs
from surfopt.workflows import batch as B
from surfopt.workflows.convert import ConvertOptions

OPTS = ConvertOptions(n=30, method="uniform")


def _run(inp, out, options=OPTS, **kw):
    notes = []
    res = B.run_batch(inp, out, options, workers=1, warn=notes.append, **kw)
    return {r["input"]: r for r in res.rows}, notes


@pytest.fixture
def converted(tmp_path):
    inp = small_inputs(tmp_path / "in", ["a.npy", "b.npy"])
    out = tmp_path / "out"
    rows, _ = _run(inp, out)
    assert {r["status"] for r in rows.values()} == {"done"}
    return inp, out


def test_an_output_the_manifest_did_not_record_is_redone(converted):
    # a worker of a killed batch wrote b.ply after its manifest entry (other options)
    inp, out = converted
    entry = json.loads((out / B.MANIFEST_NAME).read_text())["entries"]["b.npy"]
    assert set(entry["output_files"]) == {"b.ply", "b.json"}
    good = (out / "b.ply").read_bytes()
    (out / "b.ply").write_bytes(good[:-12] + b"\0" * 12)  # same size, other bytes
    rows, _ = _run(inp, out)
    assert rows["a.npy"]["status"] == "unchanged"
    assert rows["b.npy"]["status"] == "done"
    assert (out / "b.ply").read_bytes() == good


def test_entries_are_dropped_before_their_outputs_are_rewritten(converted, monkeypatch):
    """Killed at any moment after dispatch, the manifest vouches for none of the inputs being
    redone (the run is interrupted the moment the tasks are handed out)."""
    from surfopt.workflows.batch import run as run_module

    inp, out = converted
    seen = {}

    def killed(tasks, workers, on_result, fn=None):
        seen["entries"] = json.loads((out / B.MANIFEST_NAME).read_text())["entries"]
        raise KeyboardInterrupt

    monkeypatch.setattr(run_module, "run_local", killed)
    with pytest.raises(KeyboardInterrupt):
        _run(inp, out, ConvertOptions(n=40, method="uniform"))
    assert seen["entries"] == {}  # both are being redone under new options: none vouched for


def test_an_input_that_now_fails_loses_its_old_outputs(converted):
    inp, out = converted
    (inp / "a.npy").write_bytes(b"\x93NUMPY garbage" * 5)
    rows, _ = _run(inp, out)
    assert rows["a.npy"]["status"] == "failed"
    assert "its earlier outputs were removed: a.ply, a.json" in rows["a.npy"]["message"]
    assert not (out / "a.ply").exists() and not (out / "a.json").exists()
    assert (out / "b.ply").exists()
    csv_rows = {r["input"]: r for r in B.read_summary(out / "summary.csv")}
    assert "earlier outputs were removed" in csv_rows["a.npy"]["message"]
    assert csv_rows["a.npy"]["output"] == ""


@pytest.mark.parametrize(
    "text",
    [
        "[1, 2, 3]",
        '{"format": "surfopt-batch-manifest", "version": 2, "entries": {"a.npy": "done"}}',
        '{"format": "surfopt-batch-manifest", "version": 2, "entries": []}',
        '{"format": "surfopt-batch-manifest", "version": "x", "entries": {}}',
        "\x00\xff garbage {",
        '"just a string"',
    ],
)
def test_a_damaged_manifest_is_treated_as_missing(tmp_path, text):
    (tmp_path / B.MANIFEST_NAME).write_text(text, encoding="latin-1")
    notes = []
    m = B.Manifest(tmp_path, tmp_path, warn=notes.append)
    assert m.entries == {}
    assert len(notes) == 1 and notes[0].startswith(f"{tmp_path / B.MANIFEST_NAME}: ")
    assert "ignored" in notes[0]


def test_a_damaged_manifest_is_redone_end_to_end(converted):
    inp, out = converted
    (out / B.MANIFEST_NAME).write_text("[1, 2, 3]")
    rows, notes = _run(inp, out)
    assert {r["status"] for r in rows.values()} == {"done"}  # redone, not trusted
    assert any("every input will be converted" in n for n in notes), notes
    m = json.loads((out / B.MANIFEST_NAME).read_text())
    assert set(m["entries"]) == {"a.npy", "b.npy"}


def test_budget_errors_in_the_summary_name_the_file(tmp_path):
    inp = small_inputs(tmp_path / "in", ["a.npy"])
    np.save(inp / "small.npy", np.zeros((4, 5)))
    rows, _ = _run(inp, tmp_path / "out")
    msg = rows["small.npy"]["message"]
    assert rows["small.npy"]["status"] == "failed"
    assert msg == f"{inp / 'small.npy'}: n = 30 exceeds the 20 valid grid points"


def test_a_failing_input_loses_the_picture_of_an_earlier_run_too(tmp_path):
    inp = small_inputs(tmp_path / "in", ["a.npy"], shape=(12, 14))
    out = tmp_path / "out"
    B.run_batch(inp, out, OPTS, workers=1, pictures=True)
    assert (out / "a.png").is_file()
    (inp / "a.npy").write_bytes(b"not numpy")
    rows, _ = _run(inp, out)  # without --pictures now
    assert "a.ply, a.json, a.png" in rows["a.npy"]["message"]
    assert not any((out / n).exists() for n in ("a.ply", "a.json", "a.png"))
