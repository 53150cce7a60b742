"""The README's cylindrical pictures: the head of ``head_mesh.py`` unwrapped with its mesh, and
the mesh shaded from the front and from behind (across the seam).

    python data_gen/cylinder_figures.py -o docs/img
"""

from __future__ import annotations

import argparse
import importlib.util
import tempfile
from pathlib import Path

import numpy as np


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("-o", "--output", default="docs/img")
    ap.add_argument("-n", type=int, default=1500)
    ap.add_argument("--grid", default="64x128")
    ap.add_argument("--method", default="greedy")
    args = ap.parse_args(argv)
    from surfopt.io import read_surface
    from surfopt.optimize import optimize
    from surfopt.plots.cylinder import unwrapped_png, views_png

    spec = importlib.util.spec_from_file_location(
        "head_mesh", Path(__file__).with_name("head_mesh.py")
    )
    head = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(head)
    out = Path(args.output)
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "head.ply"
        head.head_mesh(np.random.default_rng(0)).export(path)
        s = read_surface(path, grid=args.grid)
        r = optimize(s, args.n, method=args.method)
    title = f"head_mesh.py --seed 0, {args.grid} grid, {args.method}, n = {args.n}"
    (out / "cylinder_unwrapped.png").write_bytes(unwrapped_png(s, r, title=title))
    (out / "cylinder_views.png").write_bytes(views_png(s, r))
    print(f"{out}/cylinder_unwrapped.png, {out}/cylinder_views.png: SSE {r.sse:.6g}")


if __name__ == "__main__":
    main()
