"""The batch overview: how well and how fast each input converted."""

from __future__ import annotations

import io

#: Above this many inputs the overview shows distributions instead of one bar per input.
MAX_BARS = 60


def overview_png(rows, *, title: str = "", dpi: int = 100) -> bytes:
    """PNG bytes: how well and how fast each input converted, failures in red.

    Up to :data:`MAX_BARS` inputs: one bar per input of RMSE (max error as a tick) and one of
    seconds. More: a histogram of RMSE and the worst inputs by RMSE.
    """
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt
    import numpy as np

    rows = list(rows)
    ok = [r for r in rows if r["status"] != "failed" and r.get("rmse") not in ("", None)]
    n_failed = sum(r["status"] == "failed" for r in rows)
    head = (
        f"{len(rows)} inputs: {sum(r['status'] == 'done' for r in rows)} converted, "
        f"{sum(r['status'] == 'unchanged' for r in rows)} unchanged, {n_failed} failed"
    )
    rmse = np.array([float(r["rmse"]) for r in ok])
    log = len(rmse) > 0 and rmse.min() > 0 and rmse.max() / rmse.min() > 50

    if len(rows) <= MAX_BARS:
        height = 1.6 + 0.26 * max(len(rows), 3)
        fig, (a1, a2) = plt.subplots(
            1, 2, figsize=(11, height), sharey=True, width_ratios=(3, 1), constrained_layout=True
        )
        y = np.arange(len(rows))
        for i, r in enumerate(rows):
            if r["status"] == "failed":
                a1.text(
                    0.01,
                    i,
                    "failed: " + _shorten(_problem(r), 80),
                    color="crimson",
                    va="center",
                    fontsize=7,
                    transform=a1.get_yaxis_transform(),
                )
                continue
            colour = "steelblue" if r["status"] == "done" else "lightsteelblue"
            a1.barh(i, float(r["rmse"]), color=colour)
            a1.plot(float(r["max_error"]), i, "|", color="k", ms=8)
            a2.barh(i, float(r["seconds"]), color=colour)
        a1.set_yticks(y, [_shorten(r["input"], 40, left=True) for r in rows], fontsize=7)
        a1.set_ylim(len(rows) - 0.5, -0.5)
        if log:
            a1.set_xscale("log")
        a1.set_xlabel("RMSE (bar) and max error (tick), height units")
        a2.set_xlabel("seconds")
        a1.grid(axis="x", alpha=0.3)
        a2.grid(axis="x", alpha=0.3)
    else:
        fig, (a1, a2) = plt.subplots(1, 2, figsize=(11, 5), constrained_layout=True)
        if len(rmse):
            bins = np.geomspace(rmse.min(), rmse.max(), 30) if log else 30
            a1.hist(rmse, bins=bins, color="steelblue")
            if log:
                a1.set_xscale("log")
        a1.set_xlabel("RMSE, height units")
        a1.set_ylabel("inputs")
        worst = sorted(ok, key=lambda r: -float(r["rmse"]))[:20]
        lines = [f"{float(r['rmse']):10.4g}  {_shorten(r['input'], 50, left=True)}" for r in worst]
        failed = [r for r in rows if r["status"] == "failed"][:10]
        lines += ["", f"{n_failed} failed:"] + [_shorten(r["input"], 60, left=True) for r in failed]
        a2.axis("off")
        a2.text(0, 1, "largest RMSE\n" + "\n".join(lines), va="top", family="monospace", fontsize=7)
    fig.suptitle(f"{title}\n{head}" if title else head, fontsize=9)
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=dpi)
    plt.close(fig)
    return buf.getvalue()


def _problem(row: dict) -> str:
    # The message starts with the input's path, which the y axis already shows.
    msg, path = str(row.get("message", "")), str(row.get("path", ""))
    return msg[len(path) + 2 :] if path and msg.startswith(path + ": ") else msg


def _shorten(text: str, width: int, left: bool = False) -> str:
    text = str(text)
    if len(text) <= width:
        return text
    return "..." + text[-(width - 3) :] if left else text[: width - 3] + "..."
