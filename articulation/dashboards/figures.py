"""Static figures for reports (matplotlib, file output only; no screen needed)."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

STRATEGY_ORDER = ("alg", "D0", "D1", "D2", "Dmax")
STRATEGY_LABELS = {"alg": "Alg", "D0": "D0", "D1": "D1", "D2": "D2", "Dmax": "Dmax"}
STRATEGY_COLOURS = {
    "alg": "#1b9e77",
    "D0": "#d95f02",
    "D1": "#7570b3",
    "D2": "#e7298a",
    "Dmax": "#66a61e",
}


def fig7_bars(rows: list[dict], path_stem: str | Path) -> list[Path]:
    """Fig. 7 style: mean absolute slip angle per case and strategy, one panel per load.

    ``rows`` are the case dicts of :func:`articulation.campaigns.paper.run_case`. Writes
    ``<stem>.png`` and ``<stem>.svg``; cases not accomplished are hatched.
    """
    loads = sorted({r["load"] for r in rows})
    cases = []
    for r in rows:
        c = (r["manoeuvre"], r["speed_kmh"])
        if c not in cases:
            cases.append(c)
    fig, axes = plt.subplots(len(loads), 1, figsize=(11, 3.6 * len(loads)), squeeze=False)
    width = 0.8 / len(STRATEGY_ORDER)
    for ax, load in zip(axes[:, 0], loads, strict=True):
        for j, s in enumerate(STRATEGY_ORDER):
            xs, hs, hatches = [], [], []
            for i, c in enumerate(cases):
                row = next(
                    (
                        r
                        for r in rows
                        if r["load"] == load
                        and r["strategy"] == s
                        and (r["manoeuvre"], r["speed_kmh"]) == c
                    ),
                    None,
                )
                if row is None:
                    continue
                xs.append(i + (j - 2) * width)
                hs.append(row["mean_abs_slip_angle_deg"])
                hatches.append("" if row["accomplished"] else "//")
            bars = ax.bar(xs, hs, width, label=STRATEGY_LABELS[s], color=STRATEGY_COLOURS[s])
            for b, h in zip(bars, hatches, strict=True):
                b.set_hatch(h)
        ax.set_xticks(np.arange(len(cases)))
        ax.set_xticklabels([f"{m}\n{v:g} km/h" for m, v in cases])
        ax.set_ylabel("mean |slip angle| [deg]")
        ax.set_title(f"Mean absolute slip angle per strategy ({load}); hatched = not accomplished")
        ax.grid(axis="y", alpha=0.3)
        ax.legend(ncol=5, fontsize=8)
    fig.tight_layout()
    stem = Path(path_stem)
    paths = [stem.with_suffix(".png"), stem.with_suffix(".svg")]
    for p in paths:
        fig.savefig(p, dpi=110)
    plt.close(fig)
    return paths
