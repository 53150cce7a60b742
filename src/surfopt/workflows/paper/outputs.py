"""The paper experiments' files: ``results.json``, ``summary.md``, figures, README section."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from .experiments import EXPERIMENTS, experiment


def medians(results: dict) -> dict:
    """Per method: median, min and max of the final best errors, and the median generations."""
    out = {}
    for m, runs in results.items():
        b = np.array([r["best_sse"] for r in runs], dtype=float)
        g = np.array([r["generations"] for r in runs], dtype=float)
        e = np.array([r["history"][-1][0] for r in runs], dtype=float)
        out[m] = {
            "median": float(np.median(b)),
            "min": float(b.min()),
            "max": float(b.max()),
            "generations": float(np.median(g)),
            "evaluations": float(np.median(e)),
            "runs": len(runs),
        }
    return out


def summary_markdown(name: str, results: dict) -> str:
    """A markdown table of the final errors per method."""
    med = medians(results)
    lines = [
        f"| {experiment(name).title} | runs | Fits | median final error | min | max | median generations |",
        "|---|---|---|---|---|---|---|",
    ]
    for m, s in med.items():
        lines.append(
            f"| {m.upper()} | {s['runs']} | {s['evaluations']:.0f} | {s['median']:.6g} | {s['min']:.6g} | "
            f"{s['max']:.6g} | {s['generations']:.0f} |"
        )
    return "\n".join(lines) + "\n"


def write_outputs(name: str, results: dict, out: Path, *, figures: bool = True):
    """``results.json``, ``summary.md`` and (with ``figures``) the PNGs, all or none."""
    from ...export.files import write_outputs as commit

    files = {
        out / "results.json": json.dumps(results, indent=1).encode(),
        out / "summary.md": summary_markdown(name, results).encode(),
    }
    if figures:
        from ...plots.paper import convergence_png, points_png, surface_png

        exp = experiment(name)
        files[out / "convergence.png"] = convergence_png(exp, results)
        files[out / "points.png"] = points_png(exp, results)
        if exp.surface is not None:
            files[out / "surface.png"] = surface_png(exp, results)
    return commit(files)


def write_readme_section(root, experiments=EXPERIMENTS, *, rel: str = "docs/paper") -> Path:
    """Compose ``root/README_section.md`` from the ``root/<experiment>/results.json`` files.

    Parameters
    ----------
    root : str or Path
        Directory holding one sub-directory per experiment.
    rel : str
        Path of ``root`` relative to the README, for the image links.
    """
    from ...export.files import write_atomic

    root = Path(root)
    rows = []
    figs = []
    for name in experiments:
        f = root / name / "results.json"
        if not f.exists():
            continue
        results = json.loads(f.read_text())
        med = medians(results)
        e, g = med.get("ega"), med.get("fga")
        if e and g:
            verdict = (
                "EGA"
                if e["median"] < g["median"]
                else ("tie" if e["median"] == g["median"] else "FGA")
            )
            rows.append(
                f"| {experiment(name).title} | {e['runs']} | {e['evaluations']:.0f} | {e['median']:.5g} "
                f"[{e['min']:.4g}, {e['max']:.4g}] | {g['median']:.5g} [{g['min']:.4g}, {g['max']:.4g}] | "
                f"{e['median'] / g['median']:.3f} | {verdict} |"
            )
        pics = ["convergence", "points"] + (["surface"] if name != "matching" else [])
        figs.append(
            f"**{experiment(name).title}**\n\n"
            + "\n".join(f"![{name} {p}]({rel}/{name}/{p}.png)" for p in pics)
            + "\n"
        )
    template = (Path(__file__).parent / "readme_section.md").read_text()
    text = template.replace("{rows}", "\n".join(rows)).replace("{figures}", "\n".join(figs))
    return write_atomic(root / "README_section.md", text.encode())
