"""Figures of the featsel evaluation (matplotlib, Agg backend, PNG files).

- :func:`figure1` -- the paper's Figure 1: percentage of features kept by each
  method on each data set, plus the average over the data sets (bars: ours;
  black ticks: the paper's counts).
- :func:`sweep_figure` -- kept features and scores against epsilon, one line
  per step-4 removal rule.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

__all__ = ["figure1", "sweep_figure", "percent_kept"]


def percent_kept(rows: list[dict]) -> tuple[list[str], list[str], np.ndarray]:
    """(datasets + ['Average'], methods, percentages [method, column])."""
    datasets = list(dict.fromkeys(r["dataset"] for r in rows))
    methods = list(dict.fromkeys(r["method"] for r in rows))
    pct = np.full((len(methods), len(datasets) + 1), np.nan)
    for r in rows:
        pct[methods.index(r["method"]), datasets.index(r["dataset"])] = 100.0 * float(r["n_selected"]) / r["n_features"]
    pct[:, -1] = np.nanmean(pct[:, :-1], axis=1)
    return datasets + ["Average"], methods, pct


def figure1(rows: list[dict], path, paper: dict | None = None) -> Path:
    """Grouped bars of the percentage of features kept; returns the PNG path."""
    from featsel.evaluate import PAPER

    paper = PAPER if paper is None else paper
    cols, methods, pct = percent_kept(rows)
    fig, ax = plt.subplots(figsize=(8, 4.2))
    width = 0.8 / len(methods)
    x = np.arange(len(cols))
    nfeat = {r["dataset"]: r["n_features"] for r in rows}
    for m, method in enumerate(methods):
        pos = x - 0.4 + width * (m + 0.5)
        ax.bar(pos, pct[m], width, label=method)
        ref = [100.0 * paper[d][method][0] / nfeat[d] if d in paper and method in paper[d] else np.nan
               for d in cols[:-1]]
        ref.append(np.nanmean(ref) if not np.all(np.isnan(ref)) else np.nan)
        ax.scatter(pos, ref, marker="_", s=120, color="black", zorder=3,
                   label="paper" if m == 0 else None)
    ax.set_xticks(x, cols)
    ax.set_ylabel("features kept (%)")
    ax.set_ylim(0, 122)
    ax.set_title("Figure 1: percentage of features selected per method")
    ax.legend(fontsize=8, ncol=6, loc="upper center")
    fig.tight_layout()
    path = Path(path)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def sweep_figure(rows: list[dict], path, name: str) -> Path:
    """Two panels: kept features vs epsilon, and NB/1-NN F1 vs epsilon, per removal rule (and tie-break)."""
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(10, 4))
    ties = {r.get("tie_break", "last") for r in rows}
    for rule in dict.fromkeys((r["removal"], r.get("tie_break", "last")) for r in rows):
        removal = rule[0] if len(ties) == 1 else f"{rule[0]}/{rule[1]}"
        rr = sorted((r for r in rows if (r["removal"], r.get("tie_break", "last")) == rule),
                    key=lambda r: r["epsilon"])
        eps = [max(r["epsilon"], 1e-12) for r in rr]
        a1.plot(eps, [r["n_selected"] for r in rr], marker="o", label=removal)
        a2.plot(eps, [r["nb_f1"] for r in rr], marker="o", label=f"NB F1 ({removal})")
        a2.plot(eps, [r["knn_f1"] for r in rr], marker="s", linestyle="--", label=f"1-NN F1 ({removal})")
    for a in (a1, a2):
        a.set_xscale("log")
        a.set_xlabel("epsilon (PDF MSE threshold)")
    a1.set_ylabel("features kept")
    a2.set_ylabel("weighted F1 (10-fold CV)")
    a1.set_title(f"{name}: kept features")
    a2.set_title(f"{name}: scores")
    a1.legend(fontsize=8)
    a2.legend(fontsize=7)
    fig.tight_layout()
    path = Path(path)
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path
