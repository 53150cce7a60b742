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
#: 2: entries record each output's size and SHA-256. 3: every file of an input is recorded
#: (companions ``.prj``, ``.mtl`` + texture, error map too) and the hashes of the other files
#: it reads (``sources_sha256``). Entries of an older version vouch for nothing.
MANIFEST_VERSION = 3


def file_sha256(path) -> str:
    """SHA-256 of a file's bytes, read in 1 MiB blocks."""
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def options_record(
    options: ConvertOptions,
    fmt,
    pictures: bool,
    *,
    color_pattern: str | None = None,
    error_maps: bool = False,
) -> dict:
    """The options that shape an input's outputs, as plain JSON data (the default method named)."""
    from ...optimize import DEFAULT_METHOD

    conv = dataclasses.asdict(options)
    conv["budget"]["method"] = options.method or DEFAULT_METHOD
    record = {"convert": conv, "format": fmt, "pictures": bool(pictures)}
    if color_pattern is not None:
        record["color_pattern"] = color_pattern
    if error_maps:
        record["error_maps"] = True
    return record


def options_sha256(record: dict) -> str:
    """SHA-256 of the canonical JSON of :func:`options_record`."""
    text = json.dumps(record, sort_keys=True, separators=(",", ":"), default=str)
    return hashlib.sha256(text.encode()).hexdigest()


class Manifest:
    """What earlier runs finished, kept in ``OUT_DIR/surfopt-manifest.json``.

    It can only under-claim: the entries of the inputs about to be converted are dropped (and
    the file rewritten) before any of their outputs is touched; an entry is written only after
    all of an input's outputs are in place, with each output's size and SHA-256; a later run
    trusts an output only when its bytes still hash to what was recorded. The file is rewritten
    whole through :func:`~surfopt.export.files.write_atomic`, so a kill at any moment leaves
    either the old or the new version. A damaged file is treated as missing (with a note).
    """

    def __init__(self, out_dir: Path, in_dir: Path, warn=None):
        self.path = Path(out_dir) / MANIFEST_NAME
        self.in_dir = Path(in_dir)
        self.entries: dict[str, dict] = {}
        self.options: dict[str, dict] = {}
        self.legacy: dict[str, dict] = {}
        if not self.path.exists():
            return
        try:
            data = json.loads(self.path.read_text())
            if not isinstance(data, dict) or data.get("format") != MANIFEST_FORMAT:
                raise ValueError("not a surfopt batch manifest")
            if not isinstance(data.get("entries"), dict):
                raise ValueError("its entries are not a JSON object")
            version = data.get("version", 0)
            if not isinstance(version, int) or version > MANIFEST_VERSION:
                raise ValueError(f"written by a newer surfopt (version {version!r})")
            entries = {k: e for k, e in data["entries"].items() if isinstance(e, dict)}
            bad = len(data["entries"]) - len(entries)
            options = data.get("options", {})
            if version < MANIFEST_VERSION:
                # vouches for nothing (its entries do not list every file); kept only to find
                # the outputs it wrote, should their input now fail
                self.legacy, entries, options = entries, {}, {}
            self.entries = entries
            self.options = dict(options) if isinstance(options, dict) else {}
            if bad and warn is not None:
                warn(f"{self.path}: {bad} damaged entries ignored; those inputs will be converted")
        except (OSError, ValueError, UnicodeDecodeError) as exc:
            self.entries, self.options, self.legacy = {}, {}, {}
            if warn is not None:
                warn(f"{self.path}: ignored ({_short(exc)}); every input will be converted")

    def current(self, job: Job, digest: str, out_dir: Path) -> dict | None:
        """The entry of ``job`` if it is still valid: same input bytes, same bytes of the other
        files it reads (a colour image), same options and, for a finished input, every output
        it wrote (companions included) present with the size and hash recorded. None means:
        convert it."""
        e = self.entries.get(job.rel)
        if e is None or job.input_sha256 is None:
            return None
        if e.get("input_sha256") != job.input_sha256 or e.get("options_sha256") != digest:
            return None
        if e.get("sources_sha256", {}) != job.sources_sha256:
            return None
        if e.get("status") == "done":
            recorded = e.get("output_files")
            if not isinstance(recorded, dict):
                return None
            possible = {o.casefold() for o in job.possible_outputs()}
            if not set(job.output_list()) <= set(recorded) or any(
                not isinstance(r, str) or r.casefold() not in possible for r in recorded
            ):
                return None
            for rel, want in recorded.items():
                if not isinstance(want, dict) or not outputs_match(out_dir / rel, want):
                    return None
        elif e.get("status") != "failed":
            return None
        return e

    def recorded_outputs(self, rel: str) -> list[str]:
        """The output paths (relative to OUT_DIR) the entry of ``rel`` lists, if any (its
        ``outputs`` and the files of ``output_files``)."""
        e = self.entries.get(rel, self.legacy.get(rel))
        if not isinstance(e, dict):
            return []
        outs = e.get("outputs")
        found = list(outs) if isinstance(outs, list) else []
        files = e.get("output_files")
        if isinstance(files, dict):
            found += list(files)
        return list(dict.fromkeys(o for o in found if isinstance(o, str)))

    def invalidate(self, rels) -> None:
        """Drop the entries of ``rels`` and rewrite the file (before their outputs change)."""
        rels = [r for r in rels if r in self.entries]
        if rels:
            for r in rels:
                del self.entries[r]
            self._write()

    def record(self, rel: str, entry: dict, options: dict, digest: str) -> None:
        """Store ``entry`` for ``rel`` and rewrite the manifest atomically."""
        self.entries[rel] = entry
        self.options[digest] = options
        self._write()

    def _write(self) -> None:
        from ...export.files import write_atomic
        from ...version import __version__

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


def output_record(path) -> dict:
    """``{"size", "sha256"}`` of a written output, for the manifest."""
    return {"size": os.stat(path).st_size, "sha256": file_sha256(path)}


def bytes_record(data: bytes) -> dict:
    """:func:`output_record` of a file holding ``data`` (what a worker committed)."""
    return {"size": len(data), "sha256": hashlib.sha256(data).hexdigest()}


def outputs_match(path: Path, want: dict) -> bool:
    """Whether the file at ``path`` still holds the bytes :func:`output_record` described."""
    try:
        if os.stat(path).st_size != want.get("size"):
            return False
        return file_sha256(path) == want.get("sha256")
    except OSError:
        return False


def _short(exc: Exception) -> str:
    text = str(exc).strip().splitlines()
    return (text[0] if text else type(exc).__name__)[:120]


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
