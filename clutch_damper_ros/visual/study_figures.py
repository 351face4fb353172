"""Figures of a study: each metric against each varied parameter; the design's feasible set
and Pareto front (headless: Agg backend)."""

from __future__ import annotations

import math
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402


def _finite(values) -> np.ndarray:
    return np.array([np.nan if v is None else v for v in values], dtype=float)


def metric_figures(table: dict, varied: list[str], metrics: list[str], folder: Path) -> list[Path]:
    """One figure per metric: a panel per varied parameter, a dot per finished case."""
    folder.mkdir(parents=True, exist_ok=True)
    ok = np.array([s == "ok" for s in table["status"]])
    paths = []
    for metric in metrics:
        y = _finite(table[metric])
        if not np.isfinite(y[ok]).any():
            continue  # e.g. loop metrics of a non-bench scenario
        fig, axes = plt.subplots(1, len(varied), figsize=(4.2 * len(varied), 3.4), squeeze=False)
        for ax, key in zip(axes[0], varied):
            x = _finite(table[key])
            ax.plot(x[ok], y[ok], "o", ms=3, alpha=0.6)
            ax.set_xlabel(key)
            ax.grid(alpha=0.3)
        axes[0][0].set_ylabel(metric)
        fig.suptitle(f"{metric}: {int(ok.sum())} cases", fontsize=10)
        fig.tight_layout()
        path = folder / f"{metric}.png"
        fig.savefig(path, dpi=110)
        plt.close(fig)
        paths.append(path)
    return paths


def _groups(table: dict, design: dict) -> np.ndarray:
    key = design.get("group_by")
    return _finite(table[key]) if key else np.zeros(len(table["status"]))


def feasible_and_pareto(table: dict, design: dict) -> tuple[np.ndarray, np.ndarray]:
    """(feasible mask, Pareto mask: feasible cases no other feasible case of the same group
    (``group_by``) beats, lower or equal in both minimised columns and lower in one)."""
    ok = np.array([s == "ok" for s in table["status"]])
    feasible = ok.copy()
    for name, bound in design["constraints"].items():
        v = _finite(table[name])
        if "max" in bound:
            feasible &= np.nan_to_num(v, nan=math.inf) <= bound["max"]
        if "min" in bound:
            feasible &= np.nan_to_num(v, nan=-math.inf) >= bound["min"]
    a, b = (_finite(table[k]) for k in design["minimise"])
    groups = _groups(table, design)
    pareto = np.zeros_like(feasible)
    for i in np.flatnonzero(feasible):
        idx = np.flatnonzero(feasible & (groups == groups[i]))
        dominated = ((a[idx] <= a[i]) & (b[idx] <= b[i]) & ((a[idx] < a[i]) | (b[idx] < b[i]))).any()
        pareto[i] = not dominated
    return feasible, pareto


def design_figure(table: dict, design: dict, path: Path) -> Path:
    """Infeasible cases grey; feasible ones and the Pareto front coloured by group."""
    feasible, pareto = feasible_and_pareto(table, design)
    ok = np.array([s == "ok" for s in table["status"]])
    kx, ky = design["minimise"]
    x, y = _finite(table[kx]), _finite(table[ky])
    groups = _groups(table, design)
    fig, ax = plt.subplots(figsize=(7.5, 5))
    ax.plot(x[ok & ~feasible], y[ok & ~feasible], "o", ms=3, color="0.75", label=f"infeasible ({int((ok & ~feasible).sum())})")
    for n, value in enumerate(np.unique(groups[ok])):
        member = groups == value
        colour = plt.cm.viridis(n / max(1, len(np.unique(groups[ok])) - 1))
        label = f"{design['group_by']} = {value:g}" if design.get("group_by") else "feasible"
        ax.plot(x[feasible & member], y[feasible & member], "o", ms=3, color=colour, alpha=0.5)
        front = pareto & member
        order = np.argsort(x[front])
        if front.any():
            ax.plot(x[front][order], y[front][order], "-s", ms=4, color=colour, label=f"{label}: front")
    bounds = ", ".join(f"{k} {'<=' if side == 'max' else '>='} {value:g}"
                       for k, b in design["constraints"].items() for side, value in b.items())
    ax.set_xlabel(kx)
    ax.set_ylabel(ky)
    ax.set_title(f"Feasible ({int(feasible.sum())} of {int(ok.sum())}): {bounds or 'all'}\n"
                 f"Pareto fronts (both minimised){' per ' + design['group_by'] if design.get('group_by') else ''}",
                 fontsize=9)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=6, ncol=2)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
