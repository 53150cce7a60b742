"""The batch's ``summary.csv``: one row per input."""

from __future__ import annotations

import csv
import io
from dataclasses import dataclass, field
from pathlib import Path

from .plan import SUMMARY_COLUMNS, Job


@dataclass
class BatchResult:
    """What :func:`run_batch` did.

    ``rows`` has one dict per input (keys :data:`SUMMARY_COLUMNS`), sorted by input; ``status``
    is ``done`` (converted now), ``unchanged`` (finished by an earlier run, kept) or ``failed``.
    """

    rows: list = field(default_factory=list)
    summary_path: Path | None = None
    overview_path: Path | None = None
    manifest_path: Path | None = None
    removed_parts: list = field(default_factory=list)
    seconds: float = 0.0

    def count(self, status: str) -> int:
        return sum(r["status"] == status for r in self.rows)

    @property
    def done(self) -> int:
        return self.count("done")

    @property
    def unchanged(self) -> int:
        return self.count("unchanged")

    @property
    def failed(self) -> int:
        return self.count("failed")


def _row(job: Job, status: str, result: dict, message: str) -> dict:
    row = {c: "" for c in SUMMARY_COLUMNS}
    row.update({k: v for k, v in result.items() if k in row})
    mesh = "" if status == "failed" else ";".join(job.outputs["mesh"])
    row.update(input=job.rel, status=status, message=message, output=mesh)
    row["path"] = str(job.input)
    return row


def summary_csv(rows) -> bytes:
    """``summary.csv``: one line per input, columns :data:`SUMMARY_COLUMNS`."""
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(SUMMARY_COLUMNS)
    for r in rows:
        w.writerow([_cell(r.get(c, "")) for c in SUMMARY_COLUMNS])
    return buf.getvalue().encode()


def _cell(v) -> str:
    if isinstance(v, float):
        return f"{v:.10g}"
    return "" if v is None else str(v)


def read_summary(path) -> list[dict]:
    """Rows of a ``summary.csv`` as dicts of strings."""
    with open(path, newline="") as fh:
        return list(csv.DictReader(fh))
