"""Folders of inputs: one mesh and one report per file, on local processes or a Dask cluster.

``run_batch(in_dir, out_dir, options)`` walks ``in_dir``, mirrors its layout in ``out_dir`` and
converts every input with :func:`surfopt.workflows.convert.convert`, each in a worker process (a local
``ProcessPoolExecutor`` with the ``spawn`` start method, or the workers of a Dask scheduler that
see the same shared filesystem). A corrupt input fails alone. A manifest in ``out_dir``, rewritten
atomically after every finished input, records what was done with the hashes of the input's bytes
and of the options that shape its output, so a rerun (also after SIGKILL) redoes only what is
missing or changed. At the end ``summary.csv`` and ``overview.png`` describe the whole batch.

>>> from surfopt.workflows.convert import ConvertOptions
>>> res = run_batch("scans", "meshes", ConvertOptions(n=1000))     # doctest: +SKIP
>>> res.failed, res.done, res.unchanged                            # doctest: +SKIP
(0, 12, 0)
"""

from __future__ import annotations

from ...plots.batch import MAX_BARS, overview_png
from ...processes import available_cores as default_workers
from ...processes import connect
from .executors import convert_task, run_dask, run_local
from .manifest import (
    MANIFEST_FORMAT,
    MANIFEST_VERSION,
    Manifest,
    _Lock,
    clean_stale_parts,
    file_sha256,
    options_record,
    options_sha256,
)
from .plan import (
    FORMATS,
    LOCK_NAME,
    MANIFEST_NAME,
    OVERVIEW_NAME,
    RESERVED,
    SUMMARY_COLUMNS,
    SUMMARY_NAME,
    Job,
    default_extensions,
    find_inputs,
    output_names,
)
from .run import run_batch
from .summary import BatchResult, read_summary, summary_csv

__all__ = [
    "BatchResult",
    "FORMATS",
    "Job",
    "LOCK_NAME",
    "MANIFEST_FORMAT",
    "MANIFEST_NAME",
    "MANIFEST_VERSION",
    "MAX_BARS",
    "Manifest",
    "OVERVIEW_NAME",
    "RESERVED",
    "SUMMARY_COLUMNS",
    "SUMMARY_NAME",
    "_Lock",
    "annotations",
    "clean_stale_parts",
    "connect",
    "convert_task",
    "default_extensions",
    "default_workers",
    "file_sha256",
    "find_inputs",
    "options_record",
    "options_sha256",
    "output_names",
    "overview_png",
    "read_summary",
    "run_batch",
    "run_dask",
    "run_local",
    "summary_csv",
]
