"""``surfopt batch``: walking, failure isolation, resuming (also after SIGKILL), local and Dask."""

from __future__ import annotations

import hashlib
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import imageio.v3 as iio
import numpy as np
import pytest
import trimesh

from surfopt.exceptions import InputError, ParameterError
from surfopt.workflows import batch as B
from surfopt.workflows.convert import ConvertOptions, convert

BIN = Path(sys.executable).parent
SURFOPT = str(BIN / "surfopt")
ARGS = ["-n", "30", "--method", "uniform"]
GOOD = ["s0.npy", "s1.npy", "s2.npy", "s3.npy", "sub/scan.png"]
BAD = ["broken.npy", "sub/trunc.png"]


def _surface(rng, H=40, W=50):
    return rng.normal(size=(H, W)).cumsum(0).cumsum(1) / 10 + rng.normal(size=(H, W))


def make_folder(root: Path, seed: int = 1) -> Path:
    """Four .npy surfaces, a 16-bit PNG in a subfolder, two corrupt files and a text file."""
    rng = np.random.default_rng(seed)
    (root / "sub").mkdir(parents=True)
    for i in range(4):
        np.save(root / f"s{i}.npy", _surface(rng))
    iio.imwrite(root / "sub" / "scan.png", (rng.random((40, 50)) * 60000).astype(np.uint16))
    (root / "broken.npy").write_bytes(b"\x93NUMPY garbage" * 7)
    (root / "sub" / "trunc.png").write_bytes((root / "sub" / "scan.png").read_bytes()[:300])
    (root / "notes.txt").write_text("not an input")
    return root


def run_cli(*args, timeout=240):
    return subprocess.run(
        [SURFOPT, "batch", *map(str, args)],
        capture_output=True,
        text=True,
        timeout=timeout,
    )


def files_under(root: Path) -> set[str]:
    return {p.relative_to(root).as_posix() for p in root.rglob("*") if p.is_file()}


def mtimes(root: Path, names) -> dict:
    return {n: (root / n).stat().st_mtime_ns for n in names}


def sha256(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def summary(out: Path) -> dict:
    return {r["input"]: r for r in B.read_summary(out / "summary.csv")}


def manifest(out: Path) -> dict:
    return json.loads((out / B.MANIFEST_NAME).read_text())


def check_outputs(inp: Path, out: Path, names=GOOD, n=30):
    """Every mesh has n vertices and matches what `convert` makes of the same input alone."""
    ref = out.parent / (out.name + "_ref")
    ref.mkdir(exist_ok=True)
    for rel in names:
        stem = rel.rsplit(".", 1)[0]
        mesh = trimesh.load(out / f"{stem}.ply", process=False)
        assert len(mesh.vertices) == n
        rep = json.loads((out / f"{stem}.json").read_text())
        direct = convert(
            inp / rel, ref / "x.ply", ConvertOptions(n=n, method="uniform"), report_path=None
        )
        assert rep["vertices_rc"] == direct["vertices_rc"]
        assert rep["triangles"] == direct["triangles"]
        assert rep["sse"] == pytest.approx(direct["sse"], rel=1e-12)
        assert rep["n_vertices"] == n and rep["grid_shape"] == [40, 50]


def check_first_run(r, inp: Path, out: Path):
    assert r.returncode == 1, r.stderr
    # five meshes and reports, mirrored; nothing for the corrupt or unknown files
    expected = {f"{g.rsplit('.', 1)[0]}.{e}" for g in GOOD for e in ("ply", "json")}
    expected |= {"summary.csv", "overview.png", B.MANIFEST_NAME, B.LOCK_NAME}
    assert files_under(out) == expected  # no .part file, no partial mesh
    for bad in BAD:
        line = [ln for ln in r.stderr.splitlines() if str(inp / bad) in ln]
        assert len(line) == 1 and line[0].startswith("surfopt: failed: "), r.stderr
    assert "Traceback" not in r.stderr
    rows = summary(out)
    assert set(rows) == set(GOOD) | set(BAD)
    for rel in GOOD:
        rep = json.loads((out / (rel.rsplit(".", 1)[0] + ".json")).read_text())
        row = rows[rel]
        assert row["status"] == "done" and row["message"] == ""
        assert (row["kind"], row["grid"], int(row["n"])) == ("height", "40x50", 30)
        assert float(row["rmse"]) == pytest.approx(rep["rmse"], rel=1e-9)
        assert float(row["sse"]) == pytest.approx(rep["sse"], rel=1e-9)
        assert float(row["max_error"]) == pytest.approx(rep["max_error"], rel=1e-9)
    assert rows["broken.npy"]["status"] == "failed"
    assert rows["broken.npy"]["message"].startswith(f"{inp / 'broken.npy'}: cannot be read")
    assert "truncated" in rows["sub/trunc.png"]["message"]
    m = manifest(out)
    assert m["format"] == B.MANIFEST_FORMAT
    for rel in GOOD + BAD:
        e = m["entries"][rel]
        assert e["input_sha256"] == sha256(inp / rel)
        assert e["status"] == ("done" if rel in GOOD else "failed")
    assert iio.imread(out / "overview.png").ndim == 3


# --------------------------------------------------------------------------------------------
# Planning units
# --------------------------------------------------------------------------------------------


def test_find_inputs_skips_hidden_unknown_and_the_output_folder(tmp_path):
    inp = make_folder(tmp_path / "in")
    (inp / ".hidden.npy").write_bytes(b"x")
    (inp / ".git").mkdir()
    np.save(inp / ".git" / "h.npy", np.zeros((3, 3)))
    (inp / "out").mkdir()
    np.save(inp / "out" / "old.npy", np.zeros((3, 3)))
    rels = [p.relative_to(inp).as_posix() for p in B.find_inputs(inp, exclude=[inp / "out"])]
    assert rels == sorted(GOOD + BAD)
    assert [p.name for p in B.find_inputs(inp, "*.png")] == ["scan.png", "trunc.png"]
    assert [p.name for p in B.find_inputs(inp, "sub/s*")] == ["scan.png"]
    assert [p.name for p in B.find_inputs(inp, "*.txt")] == ["notes.txt"]


def test_output_names_mirror_and_resolve_clashes():
    names = B.output_names(["a/x.npy", "a/x.png", "b/y.tif", "overview.npy"], "obj", True)
    # an OBJ's texture is y.png, so the picture takes another name
    assert names["b/y.tif"] == {
        "mesh": ["b/y.obj"],
        "report": "b/y.json",
        "picture": "b/y.picture.png",
        "error_map": None,
        "companions": ["b/y.prj", "b/y.mtl", "b/y.png"],
    }
    assert names["a/x.npy"]["mesh"] == ["a/x.npy.obj"]
    assert names["a/x.png"]["mesh"] == ["a/x.png.obj"]
    # overview.png is the batch's: the texture may not take it
    assert names["overview.npy"]["companions"][-1] == "overview.npy.png"
    assert B.output_names(["overview.npy"])["overview.npy"]["mesh"] == ["overview.ply"]
    assert B.output_names(["overview.npy"], "ply", True)["overview.npy"]["picture"] == (
        "overview.npy.png"
    )
    many = B.output_names(["d/a.tif"], "ply,glb,terrain", error_maps=True)["d/a.tif"]
    assert many["mesh"] == ["d/a.ply", "d/a.glb", "d/a.terrain"]
    assert many["error_map"] == "d/a.error.tif" and many["companions"] == ["d/a.prj"]
    assert B.output_names(["a.tif"], ["terrain"])["a.tif"]["companions"] == []  # no .prj
    with pytest.raises(ParameterError, match="both write"):
        B.output_names(["a.npy", "a.png", "a.npy.npy"])
    with pytest.raises(ParameterError, match="--format"):
        B.output_names(["a.npy"], "fbx")


def test_options_hash_tracks_what_shapes_the_output():
    base = ConvertOptions(n=30, method="uniform")
    d = B.options_sha256(B.options_record(base, "ply", False))
    same = ConvertOptions(n=30, method="uniform")
    assert B.options_sha256(B.options_record(same, "ply", False)) == d
    changed = [
        (ConvertOptions(n=31, method="uniform"), "ply", False),
        (ConvertOptions(n=30, method="random"), "ply", False),
        (ConvertOptions(n=30, method="uniform", seed=1), "ply", False),
        (ConvertOptions(n=30, method="uniform", importer={"z_scale": 2.0}), "ply", False),
        (ConvertOptions(n=30, method="uniform", ascii=True), "ply", False),
        (base, "obj", False),
        (base, "ply", True),
    ]
    digests = {B.options_sha256(B.options_record(*c)) for c in changed}
    assert d not in digests and len(digests) == len(changed)
    from surfopt.optimize import DEFAULT_METHOD

    default = ConvertOptions(n=30)
    named = ConvertOptions(n=30, method=DEFAULT_METHOD)
    assert B.options_record(default, "ply", False) == B.options_record(named, "ply", False)


def test_clean_stale_parts_removes_only_temp_files(tmp_path):
    (tmp_path / "a").mkdir()
    for name in (".x.ply.abc123.part", "a/.r.json.zz.part"):
        (tmp_path / name).write_bytes(b"half")
    for name in ("x.ply", "a/r.json", "a/notes.part", ".keep"):
        (tmp_path / name).write_bytes(b"whole")
    removed = B.clean_stale_parts(tmp_path)
    assert sorted(p.name for p in removed) == [".r.json.zz.part", ".x.ply.abc123.part"]
    assert files_under(tmp_path) == {"x.ply", "a/r.json", "a/notes.part", ".keep"}


def test_overview_for_many_inputs_is_a_png():
    rng = np.random.default_rng(0)
    rows = [
        {"input": f"d/{i}.npy", "status": "done", "rmse": r, "max_error": 3 * r, "seconds": 0.1}
        for i, r in enumerate(rng.lognormal(size=B.MAX_BARS + 5))
    ]
    rows.append({"input": "bad.npy", "status": "failed", "message": "bad.npy: is empty"})
    for few in (False, True):
        png = B.overview_png(rows[-8:] if few else rows, title="t")
        assert iio.imread(png).ndim == 3


# --------------------------------------------------------------------------------------------
# End to end on one machine
# --------------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def local_run(tmp_path_factory):
    """The scan folder converted once by two local worker processes: (input, output, process)."""
    root = tmp_path_factory.mktemp("local")
    inp = make_folder(root / "in")
    out = root / "out"
    return inp, out, run_cli(inp, "-o", out, *ARGS, "--workers", "2")


def copy_run(local_run, tmp_path):
    """A private copy of the converted folders (mtimes kept; the manifest is relative)."""
    import shutil

    inp, out, _ = local_run
    shutil.copytree(inp, tmp_path / "in", copy_function=shutil.copy2)
    shutil.copytree(out, tmp_path / "out", copy_function=shutil.copy2)
    return tmp_path / "in", tmp_path / "out"


def test_batch_converts_five_and_names_both_failures(local_run):
    inp, out, r = local_run
    check_first_run(r, inp, out)
    assert "batch" in r.stderr  # the progress bar (not silenced)
    check_outputs(inp, out)


def test_rerun_redoes_nothing(local_run, tmp_path):
    inp, out = copy_run(local_run, tmp_path)
    outputs = sorted(files_under(out) - {"summary.csv", "overview.png", B.MANIFEST_NAME})
    before = mtimes(out, outputs)
    entries = manifest(out)["entries"]
    # still non-zero, the failures named again; -q: no bar, no summary line
    r = run_cli(inp, "-o", out, *ARGS, "-q")
    assert r.returncode == 1, r.stderr
    assert mtimes(out, outputs) == before
    assert manifest(out)["entries"] == entries
    lines = r.stderr.splitlines()
    assert len(lines) == 2 and all(ln.startswith("surfopt: failed: ") for ln in lines)
    assert all(str(inp / b) in r.stderr for b in BAD)
    rows = summary(out)
    assert {rows[g]["status"] for g in GOOD} == {"unchanged"}
    assert {rows[b]["status"] for b in BAD} == {"failed"}
    # once the corrupt files are gone, the batch succeeds, still redoing nothing
    (inp / "broken.npy").unlink()
    (inp / "sub" / "trunc.png").unlink()
    r = run_cli(inp, "-o", out, *ARGS, "-q")
    assert r.returncode == 0 and r.stderr == "", r.stderr
    assert set(summary(out)) == set(GOOD) and mtimes(out, outputs) == before


def test_changed_input_or_missing_output_is_redone_alone(local_run, tmp_path):
    inp, out = copy_run(local_run, tmp_path)
    outputs = sorted(files_under(out) - {"summary.csv", "overview.png", B.MANIFEST_NAME})
    before = mtimes(out, outputs)
    np.save(inp / "s1.npy", _surface(np.random.default_rng(99)))
    (out / "s2.json").unlink()
    r = run_cli(inp, "-o", out, *ARGS, "-q", "--workers", "1")
    assert r.returncode == 1, r.stderr
    after = mtimes(out, outputs)
    assert {k for k in outputs if after[k] != before[k]} == {
        "s1.ply",
        "s1.json",
        "s2.ply",
        "s2.json",
    }
    rows = summary(out)
    assert [g for g in GOOD if rows[g]["status"] == "done"] == ["s1.npy", "s2.npy"]
    assert manifest(out)["entries"]["s1.npy"]["input_sha256"] == sha256(inp / "s1.npy")
    check_outputs(inp, out, ["s1.npy", "s2.npy"])


def test_batch_options_and_bad_arguments(tmp_path):
    inp = make_folder(tmp_path / "in")
    cases = [
        (
            [inp, "-o", tmp_path / "o1", *ARGS, "--workers", "2", "--scheduler", "tcp://x:1"],
            "not both",
        ),
        ([tmp_path / "nope", "-o", tmp_path / "o2", *ARGS], "no such folder"),
        ([inp, "-o", tmp_path / "o3", "--method", "uniform"], "-n N or --fraction"),
        ([inp, "-o", tmp_path / "o4", *ARGS, "--pattern", "*.stl"], "no file in it matches"),
        ([inp, "-o", tmp_path / "o5", "-n", "2", "--method", "uniform"], "at least 3"),
        ([inp, "-o", tmp_path / "o6", "-n", "30", "--method", "nosuch"], "unknown method"),
        ([inp, "-o", inp, *ARGS], "must differ"),
    ]
    from click.testing import CliRunner

    from surfopt.cli import cli

    for args, message in cases:
        r = CliRunner().invoke(cli, ["batch", *map(str, args)])
        assert r.exit_code != 0
        assert r.stderr.count("\n") == 1 and message in r.stderr, r.stderr
        assert r.stderr.startswith("surfopt: error: ") and r.stdout == ""
    assert not [i for i in range(1, 7) if (tmp_path / f"o{i}").exists()]


def test_every_convert_option_reaches_the_conversions():
    from surfopt.cli.batch import batch
    from surfopt.cli.options import convert_options

    args = ["in", "-o", "out", "-n", "30", "--seed", "3", "--z-scale", "2", "--spacing", "0.5"]
    args += ["--method", "uniform", "--time-limit", "9", "--kind", "height", "--ascii"]
    ctx = batch.make_context("batch", args)
    params = dict(ctx.params)
    opts = convert_options(params, ascii=params.pop("ascii"), baselines=params.pop("baselines"))
    assert (opts.n, opts.seed, opts.method, opts.time_limit, opts.kind) == (
        30,
        3,
        "uniform",
        9.0,
        "height",
    )
    assert opts.importer == {"z_scale": 2.0, "spacing": "0.5"} and opts.ascii


def test_run_batch_python_api_with_pattern_format_and_options(tmp_path):
    inp = make_folder(tmp_path / "in")
    out = inp / "meshes"  # inside IN_DIR: it must not be walked
    res = B.run_batch(
        inp,
        out,
        ConvertOptions(fraction=0.02, method="uniform", importer={"z_scale": 2.0}),
        fmt="obj",
        pattern="s[01].npy",
        workers=1,
    )
    assert (res.done, res.failed, res.unchanged) == (2, 0, 0)
    for name in ("s0", "s1"):
        rep = json.loads((out / f"{name}.json").read_text())
        assert rep["n_vertices"] == round(0.02 * 40 * 50)
        z = np.load(inp / f"{name}.npy") * 2.0
        v = np.array(rep["vertices_rc"])
        mesh = trimesh.load(out / f"{name}.obj", process=False)
        np.testing.assert_allclose(mesh.vertices[:, 2], z[v[:, 0], v[:, 1]])
    again = B.run_batch(
        inp,
        out,
        ConvertOptions(fraction=0.02, method="uniform"),
        fmt="obj",
        pattern="s[01].npy",
        workers=1,
    )
    assert again.done == 2  # z_scale changed: redone
    with B._Lock(out.resolve()), pytest.raises(InputError, match="another surfopt batch"):
        B.run_batch(inp, out, ConvertOptions(n=30, method="uniform"), pattern="s0.npy")


# --------------------------------------------------------------------------------------------
# SIGKILL and resume
# --------------------------------------------------------------------------------------------


@pytest.mark.slow
def test_sigkill_leaves_no_partial_file_and_resumes(tmp_path):
    rng = np.random.default_rng(5)
    inp = tmp_path / "in"
    (inp / "d").mkdir(parents=True)
    names = [f"d/k{i:02d}.npy" if i % 2 else f"k{i:02d}.npy" for i in range(8)]
    for rel in names:
        np.save(inp / rel, _surface(rng))
    out = tmp_path / "out"
    # pictures make each input take a moment, so the kill lands mid-batch
    cmd = [SURFOPT, "batch", str(inp), "-o", str(out), *ARGS, "--pictures", "--workers", "1"]
    p = subprocess.Popen(
        cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True
    )
    try:
        deadline = time.monotonic() + 120
        done_at_kill = []
        while time.monotonic() < deadline and p.poll() is None:
            try:
                done_at_kill = list(manifest(out)["entries"])
            except (FileNotFoundError, json.JSONDecodeError):
                pass
            if len(done_at_kill) >= 2:
                break
            time.sleep(0.02)
        assert p.poll() is None, "batch ended before it could be killed"
        os.killpg(p.pid, signal.SIGKILL)  # the batch and its worker processes
        p.wait(timeout=30)
    finally:
        if p.poll() is None:
            os.killpg(p.pid, signal.SIGKILL)
            p.wait(timeout=30)
    m = manifest(out)  # always whole: it is replaced atomically
    finished = sorted(m["entries"])
    assert 2 <= len(finished) < len(names)
    assert all(m["entries"][k]["status"] == "done" for k in finished)
    # every file under its final name is complete; only dot-prefixed .part temp files may be torn
    for f in files_under(out):
        name = f.rsplit("/", 1)[-1]
        if name.endswith(".part"):
            assert name.startswith(".")
        elif f.endswith(".ply"):
            assert len(trimesh.load(out / f, process=False).vertices) == 30
        elif f.endswith(".json"):
            json.loads((out / f).read_text())
        elif f.endswith(".png"):
            assert iio.imread(out / f).ndim == 3
    kept = [o for k in finished for o in m["entries"][k]["outputs"]]
    assert len(kept) == 3 * len(finished)
    before = mtimes(out, kept)

    r = run_cli(inp, "-o", out, *ARGS, "--pictures", "--workers", "1", "-q")
    assert r.returncode == 0, r.stderr
    assert mtimes(out, kept) == before  # finished ones were not redone
    rows = summary(out)
    assert set(rows) == set(names)
    assert {k for k, row in rows.items() if row["status"] == "unchanged"} == set(finished)
    assert {row["status"] for k, row in rows.items() if k not in finished} == {"done"}
    assert not [f for f in files_under(out) if f.endswith(".part")]
    check_outputs(inp, out, names[:4])


# --------------------------------------------------------------------------------------------
# Dask: a real scheduler and worker on 127.0.0.1
# --------------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def dask_cluster(tmp_path_factory):
    """``dask scheduler`` and one ``dask worker`` on loopback; always stopped afterwards."""
    distributed = pytest.importorskip("distributed")
    d = tmp_path_factory.mktemp("dask")
    info = d / "scheduler.json"
    procs = []

    def start(args, log):
        with open(d / log, "wb") as fh:
            procs.append(
                subprocess.Popen(
                    [str(BIN / "dask"), *args],
                    stdout=fh,
                    stderr=subprocess.STDOUT,
                    cwd=d,
                    start_new_session=True,
                )
            )

    client = None
    try:
        start(
            ["scheduler", "--host", "127.0.0.1", "--port", "0", "--no-dashboard",
             "--scheduler-file", str(info)],
            "scheduler.log",
        )  # fmt: skip
        deadline = time.monotonic() + 90
        while not info.exists() and time.monotonic() < deadline:
            assert procs[0].poll() is None, (d / "scheduler.log").read_text()
            time.sleep(0.1)
        address = json.loads(info.read_text())["address"]
        assert address.startswith("tcp://127.0.0.1:")
        start(
            ["worker", address, "--host", "127.0.0.1", "--nworkers", "1", "--nthreads", "1",
             "--no-dashboard", "--death-timeout", "60", "--local-directory", str(d / "w")],
            "worker.log",
        )  # fmt: skip
        client = distributed.Client(address, timeout=60, set_as_default=False)
        client.wait_for_workers(1, timeout=120)
        yield address, client
    finally:
        if client is not None:
            client.close()
        for p in reversed(procs):
            if p.poll() is None:
                os.killpg(p.pid, signal.SIGTERM)
                try:
                    p.wait(timeout=20)
                except subprocess.TimeoutExpired:
                    os.killpg(p.pid, signal.SIGKILL)
                    p.wait(timeout=20)


def test_batch_on_a_loopback_dask_cluster(tmp_path, dask_cluster):
    address, client = dask_cluster
    worker_pids = set(client.run(os.getpid).values())
    inp = make_folder(tmp_path / "in")
    out = tmp_path / "out"
    r = run_cli(inp, "-o", out, *ARGS, "--scheduler", address)
    check_first_run(r, inp, out)
    check_outputs(inp, out)
    m = manifest(out)
    ran_on = {int(e["worker"].rsplit(":", 1)[1]) for e in m["entries"].values()}
    assert ran_on <= worker_pids  # the Dask worker did the work, not the batch process
    outputs = sorted(files_under(out) - {"summary.csv", "overview.png", B.MANIFEST_NAME})
    before = mtimes(out, outputs)

    np.save(inp / "s3.npy", _surface(np.random.default_rng(7)))
    r2 = run_cli(inp, "-o", out, *ARGS, "--scheduler", address, "-q")
    assert r2.returncode == 1, r2.stderr
    after = mtimes(out, outputs)
    assert {k for k in outputs if after[k] != before[k]} == {"s3.ply", "s3.json"}
    rows = summary(out)
    assert [g for g in GOOD if rows[g]["status"] == "done"] == ["s3.npy"]
    check_outputs(inp, out, ["s3.npy"])


def test_scheduler_that_cannot_see_the_folders_is_refused(tmp_path, dask_cluster):
    from surfopt.workflows.batch import run_dask

    address, client = dask_cluster
    task = {"input": "/nonexistent/x.npy"}
    with pytest.raises(ParameterError, match="shared filesystem"):
        run_dask([task], client, None, in_dir="/nonexistent/in", out_dir=str(tmp_path))
