"""``workflows/batch/executors.py``: local workers die with their batch (issue 10 item 2)."""

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from conftest import crashy, small_inputs
from surfopt.workflows import batch as B


def _children(pid: int) -> list[int]:
    """Live pool workers (``spawn_main``) whose parent is ``pid``."""
    out = []
    for d in Path("/proc").iterdir():
        if not d.name.isdigit():
            continue
        try:
            stat = (d / "stat").read_text()
            cmd = (d / "cmdline").read_bytes()
        except OSError:
            continue
        fields = stat.rsplit(")", 1)[1].split()
        if int(fields[1]) == pid and b"spawn_main" in cmd and fields[0] != "Z":
            out.append(int(d.name))
    return out


def _alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state != "Z"


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc")
@pytest.mark.parametrize("sig", [signal.SIGKILL, signal.SIGTERM])
def test_workers_die_with_their_batch(tmp_path, sig):
    inp = small_inputs(tmp_path / "in", [f"k{i}.npy" for i in range(8)], shape=(120, 160))
    out = tmp_path / "out"
    exe = str(Path(sys.executable).parent / "surfopt")
    cmd = [exe, "batch", str(inp), "-o", str(out), "-n", "300", "--method", "uniform"]
    p = subprocess.Popen(
        [*cmd, "--pictures", "--workers", "2", "-q"],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        start_new_session=True,
    )
    try:
        workers, deadline = [], time.monotonic() + 120
        while time.monotonic() < deadline and p.poll() is None:
            workers = _children(p.pid)
            entries = {}
            try:
                entries = json.loads((out / B.MANIFEST_NAME).read_text())["entries"]
            except (OSError, ValueError):
                pass
            if len(workers) == 2 and entries:
                break
            time.sleep(0.05)
        assert p.poll() is None and workers, "the batch ended before it could be killed"
        os.kill(p.pid, sig)  # the batch process only, not its process group
        p.wait(timeout=30)
        deadline = time.monotonic() + 10
        while time.monotonic() < deadline and any(_alive(w) for w in workers):
            time.sleep(0.05)
        assert not any(_alive(w) for w in workers), "a worker outlived its batch"
    finally:
        os.killpg(p.pid, signal.SIGKILL) if p.poll() is None else None
        for w in _children(p.pid):
            os.kill(w, signal.SIGKILL)
    # nothing is written after the batch died
    before = {f: f.stat().st_mtime_ns for f in out.rglob("*") if f.is_file()}
    time.sleep(1.5)
    assert {f: f.stat().st_mtime_ns for f in out.rglob("*") if f.is_file()} == before


def test_a_worker_crash_fails_only_its_input():
    tasks = [{"input": name} for name in ("a", "bad", "c", "d")]
    got = {}
    B.run_local(tasks, 2, lambda t, o: got.setdefault(t["input"], o), fn=crashy)
    assert set(got) == {"a", "bad", "c", "d"}
    assert not got["bad"]["ok"] and "worker process died" in got["bad"]["message"]
    assert all(got[k]["ok"] and got[k]["pid"] != os.getpid() for k in "acd")
