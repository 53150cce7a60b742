"""The batch manifest: what earlier runs finished, and the lock one batch holds on OUT_DIR."""

from __future__ import annotations

import dataclasses
import hashlib
import json
import os
import time
from pathlib import Path

from ...exceptions import InputError
from ..convert import ConvertOptions
from .plan import LOCK_NAME, MANIFEST_NAME, Job

MANIFEST_FORMAT = "surfopt-batch-manifest"
MANIFEST_VERSION = 1


def file_sha256(path) -> str:
    """SHA-256 of a file's bytes, read in 1 MiB blocks."""
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def options_record(options: ConvertOptions, fmt: str, pictures: bool) -> dict:
    """The options that shape an input's outputs, as plain JSON data (the default method named)."""
    from ...optimize import DEFAULT_METHOD

    conv = dataclasses.asdict(options)
    conv["method"] = options.method or DEFAULT_METHOD
    return {"convert": conv, "format": fmt, "pictures": bool(pictures)}


def options_sha256(record: dict) -> str:
    """SHA-256 of the canonical JSON of :func:`options_record`."""
    text = json.dumps(record, sort_keys=True, separators=(",", ":"), default=str)
    return hashlib.sha256(text.encode()).hexdigest()


class Manifest:
    """What earlier runs finished, kept in ``OUT_DIR/surfopt-manifest.json``.

    The file is rewritten whole through :func:`~surfopt.export.files.write_atomic` after each
    finished input, so a kill at any moment leaves either the old or the new version.
    """

    def __init__(self, out_dir: Path, in_dir: Path, warn=None):
        self.path = Path(out_dir) / MANIFEST_NAME
        self.in_dir = Path(in_dir)
        self.entries: dict[str, dict] = {}
        self.options: dict[str, dict] = {}
        if self.path.exists():
            try:
                data = json.loads(self.path.read_text())
                if data.get("format") != MANIFEST_FORMAT or not isinstance(
                    data.get("entries"), dict
                ):
                    raise ValueError("not a surfopt batch manifest")
                if data.get("version", 0) > MANIFEST_VERSION:
                    raise ValueError(f"written by a newer surfopt (version {data['version']})")
                self.entries = dict(data["entries"])
                self.options = dict(data.get("options", {}))
            except (OSError, ValueError) as exc:
                if warn is not None:
                    warn(f"{self.path}: ignored ({exc}); every input will be converted")

    def current(self, job: Job, digest: str, out_dir: Path) -> dict | None:
        """The entry of ``job`` if it is still valid: same input bytes, same options, outputs
        present (for a finished input). None means: convert it."""
        e = self.entries.get(job.rel)
        if e is None or job.input_sha256 is None:
            return None
        if e.get("input_sha256") != job.input_sha256 or e.get("options_sha256") != digest:
            return None
        if e.get("status") == "done":
            if sorted(e.get("outputs", [])) != sorted(job.output_list()):
                return None
            if not all((out_dir / o).is_file() for o in job.output_list()):
                return None
        return e

    def record(self, rel: str, entry: dict, options: dict, digest: str) -> None:
        """Store ``entry`` for ``rel`` and rewrite the manifest atomically."""
        from ... import __version__
        from ...export.files import write_atomic

        self.entries[rel] = entry
        self.options[digest] = options
        used = {e.get("options_sha256") for e in self.entries.values()}
        data = {
            "format": MANIFEST_FORMAT,
            "version": MANIFEST_VERSION,
            "surfopt_version": __version__,
            "input_dir": str(self.in_dir),
            "updated_at": _now(),
            "options": {k: v for k, v in self.options.items() if k in used},
            "entries": {k: self.entries[k] for k in sorted(self.entries)},
        }
        write_atomic(self.path, (json.dumps(data, indent=1) + "\n").encode())


def clean_stale_parts(out_dir) -> list[Path]:
    """Delete the temporary ``.NAME.*.part`` files a killed run left under ``out_dir``."""
    removed = []
    for dirpath, _dirs, files in os.walk(out_dir):
        for name in files:
            if name.startswith(".") and name.endswith(".part"):
                p = Path(dirpath) / name
                try:
                    p.unlink()
                    removed.append(p)
                except FileNotFoundError:
                    pass
    return removed


def _now() -> str:
    return time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())


class _Lock:
    """An exclusive ``flock`` on OUT_DIR's lock file: one batch writes a folder at a time.

    The kernel drops it when the process dies, SIGKILL included.
    """

    def __init__(self, out_dir: Path):
        self.path = out_dir / LOCK_NAME
        self.fd = None

    def __enter__(self):
        try:
            import fcntl
        except ImportError:  # not POSIX: no lock
            return self
        self.fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o644)
        try:
            fcntl.flock(self.fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            os.close(self.fd)
            self.fd = None
            raise InputError(
                self.path.parent, "another surfopt batch is writing this folder"
            ) from None
        except OSError:  # filesystems without flock (some NFS set-ups): go on unlocked
            pass
        return self

    def __exit__(self, *exc):
        if self.fd is not None:
            os.close(self.fd)
            self.fd = None
