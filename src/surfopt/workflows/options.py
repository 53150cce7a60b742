"""The options of one conversion, in typed parts, validated once when they are made.

:class:`ConvertOptions` is made of a :class:`BudgetOptions` (how many vertices, which method,
for how long), a :class:`ModelOptions` (the mesh model beyond the paper's), a
:class:`SourceOptions` (which importer, with which options) and an
:class:`~surfopt.export.ExportOptions`; tiling has its own
:class:`~surfopt.workflows.tiled.TileOptions`. Each part checks its own fields; the
shorthands that reach across parts (``--quality best``, ``--preset``, ``--workers``) are
resolved once, by :mod:`surfopt.workflows.presets`. A field whose metadata says ``tiles=False``
(or names the values it allows) is one the tiled conversion refuses when it is set
(:func:`surfopt.workflows.tiled.untiled_only`).

``ConvertOptions`` also takes and reads its parts' fields by their flat names (``n=``,
``options.method``, ``options.importer``), the names of the command's options.

>>> opts = ConvertOptions(n=1000, method="greedy", z_scale=None)   # doctest: +SKIP
>>> opts.budget.n, opts.model.positions, opts.source.kind
(1000, 'grid', 'auto')
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

import numpy as np

from ..exceptions import ParameterError
from ..export.bundle import ExportOptions

#: Field metadata of an option the tiled conversion does not take.
UNTILED = {"tiles": False}


@dataclass(frozen=True)
class BudgetOptions:
    """How many vertices, chosen by which method, for how long.

    ``n`` or ``fraction`` (of the valid points) sets the vertex count; ``time_limit`` and
    ``max_evaluations`` bound the method (none: it stops when it stalls); ``quality``,
    ``preset`` and ``workers`` are the command's shorthands, already resolved into the other
    fields and ``method_options`` (:mod:`surfopt.workflows.presets`).
    """

    n: int | None = None
    fraction: float | None = None
    method: str | None = None
    seed: int = 0
    time_limit: float | None = None
    max_evaluations: int | None = None
    method_options: dict = field(default_factory=dict)
    quality: str = "default"
    preset: str | None = None
    workers: int | None = None

    def __post_init__(self):
        # Checked when the options are made (before any file is read), so a bad option gets
        # its own message instead of one about the surface it was applied to.
        if self.n is not None and self.fraction is not None:
            raise ParameterError("give exactly one of -n N or --fraction F, not both")
        if self.fraction is not None:
            f = float(self.fraction)
            if not (np.isfinite(f) and 0 < f <= 1):
                raise ParameterError(f"--fraction must be in (0, 1], got {f:g}")
        if self.time_limit is not None:
            t = float(self.time_limit)
            if not (np.isfinite(t) and t > 0):
                # a conversion's limit is shortened by what reading took; 0 or less would
                # silently become "the greedy mesh", which nobody asks for by a time limit
                raise ParameterError(
                    f"--time-limit must be a positive number of seconds, got {t:g}"
                )
        if self.max_evaluations is not None and not int(self.max_evaluations) >= 1:
            raise ParameterError(
                f"--max-evaluations must be at least 1, got {self.max_evaluations}"
            )


@dataclass(frozen=True)
class ModelOptions:
    """The mesh model beyond the paper's (:mod:`surfopt.optimize.refine`) and error targets."""

    #: "delaunay" or "ddt" (flips).
    triangulation: str = field(default="delaunay", metadata=UNTILED)
    #: "grid" or "lsq" (least-squares vertex heights).
    heights: str = field(default="grid", metadata=UNTILED)
    #: Seconds of selection exchanges under that model, after the method (None: off).
    in_loop: float | None = field(default=None, metadata=UNTILED)
    #: "grid" or "free" (vertices off the grid points, :mod:`surfopt.optimize.free_positions`).
    positions: str = field(default="grid", metadata=UNTILED)
    #: Error bounds: the smallest n meeting them (:mod:`surfopt.optimize.target`); -n /
    #: --fraction, if given, cap n.
    target_rmse: float | None = field(default=None, metadata=UNTILED)
    target_max_error: float | None = field(default=None, metadata=UNTILED)

    @property
    def has_target(self) -> bool:
        return self.target_rmse is not None or self.target_max_error is not None

    def keywords(self) -> dict:
        """The refinement keywords of :func:`surfopt.optimize.optimize`."""
        return {
            "triangulation": self.triangulation,
            "heights": self.heights,
            "in_loop": self.in_loop,
            "positions": self.positions,
        }


@dataclass(frozen=True)
class SourceOptions:
    """Which importer reads the input, with which options (``z_scale``, ``spacing``, ...,
    passed to :func:`surfopt.io.read_surface`, which checks them)."""

    kind: str = field(default="auto", metadata={"tiles": ("auto", "height")})
    options: dict = field(default_factory=dict)


#: The parts' fields by their flat names (``n`` -> ``("budget", "n")``).
FLAT_NAMES = {
    **{f.name: ("budget", f.name) for f in dataclasses.fields(BudgetOptions)},
    **{f.name: ("model", f.name) for f in dataclasses.fields(ModelOptions)},
    "kind": ("source", "kind"),
    "importer": ("source", "options"),
}
_PARTS = {"budget": BudgetOptions, "model": ModelOptions, "source": SourceOptions}


@dataclass(init=False)
class ConvertOptions:
    """Everything ``surfopt convert`` takes besides the input and output paths.

    Parameters
    ----------
    budget : BudgetOptions, optional
    model : ModelOptions, optional
    source : SourceOptions, optional
    export : ExportOptions, optional
    baselines : bool
        Also run the baselines (fast-simplification, greedy, pydelatin) at the same n and add
        their figures, and our SSE's ratio to each, to the report (``baselines`` section).
    ascii : bool
        The export's ``ascii`` (ASCII PLY / STL), as the command spells it.
    **flat
        Any part's field by its name (``n``, ``method``, ``positions``, ``kind``,
        ``importer``, ...: :data:`FLAT_NAMES`), instead of the part.
    """

    budget: BudgetOptions
    model: ModelOptions
    source: SourceOptions
    export: ExportOptions
    baselines: bool = field(default=False, metadata=UNTILED)

    def __init__(
        self, budget=None, model=None, source=None, export=None, baselines=False, ascii=False,
        **flat,
    ):  # fmt: skip
        unknown = sorted(set(flat) - set(FLAT_NAMES))
        if unknown:
            raise TypeError(f"ConvertOptions: unknown option(s) {', '.join(unknown)}")
        given = {"budget": budget, "model": model, "source": source}
        parts = {}
        for name, cls in _PARTS.items():
            values = {f: flat[k] for k, (p, f) in FLAT_NAMES.items() if p == name and k in flat}
            if values and given[name] is not None:
                raise TypeError(f"ConvertOptions: give {name}= or its fields, not both")
            parts[name] = given[name] if given[name] is not None else cls(**values)
        export = ExportOptions() if export is None else export
        if ascii and not export.ascii:  # one switch: the export's
            export = dataclasses.replace(export, ascii=True)
        self.budget, self.model = _resolved(parts["budget"], parts["model"])
        self.source = parts["source"]
        self.export = export
        self.baselines = bool(baselines)

    @property
    def has_target(self) -> bool:
        return self.model.has_target

    @property
    def ascii(self) -> bool:
        return self.export.ascii

    def model_options(self) -> dict:
        """The refinement keywords of :func:`surfopt.optimize.optimize`."""
        return self.model.keywords()

    def vertex_count(self, n_valid: int) -> int:
        """The vertex count for a surface with ``n_valid`` valid points (with a target and no
        -n / --fraction: ``n_valid``, the cap of the search).

        ``--fraction`` gives ``round(fraction * n_valid)`` as it is, also below 3:
        :func:`surfopt.workflows.convert.checked_vertex_count` says what that n is short of."""
        b = self.budget
        if self.has_target and b.n is None and b.fraction is None:
            return n_valid
        if (b.n is None) == (b.fraction is None):
            raise ParameterError("give exactly one of -n N or --fraction F")
        if b.n is not None:
            return b.n
        return int(round(float(b.fraction) * n_valid))


def _flat(name):
    part, attr = FLAT_NAMES[name]
    return property(lambda self: getattr(getattr(self, part), attr), doc=f"``{part}.{attr}``.")


for _name in FLAT_NAMES:
    setattr(ConvertOptions, _name, _flat(_name))


def _resolved(budget: BudgetOptions, model: ModelOptions):
    """The budget and model with the shorthands resolved (:mod:`surfopt.workflows.presets`);
    resolving twice changes nothing."""
    from .presets import method_keywords, resolve_quality

    positions, time_limit = resolve_quality(
        budget.quality,
        positions=model.positions,
        time_limit=budget.time_limit,
        max_evaluations=budget.max_evaluations,
    )
    keywords = method_keywords(budget.method, preset=budget.preset, workers=budget.workers)
    budget = dataclasses.replace(
        budget, time_limit=time_limit, method_options={**budget.method_options, **keywords}
    )
    return budget, dataclasses.replace(model, positions=positions)
