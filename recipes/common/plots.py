"""PNG plots for the run directory (matplotlib, no display needed)."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402


def line_plot(path: Path, x, series: dict[str, list[float]], *, xlabel: str, ylabel: str, title: str,
              hlines: dict[str, float] | None = None, logx: bool = False) -> Path:
    """One line per series, dashed reference lines from ``hlines`` (e.g. the optimum or V*)."""
    fig, ax = plt.subplots(figsize=(8, 5))
    for label, y in series.items():
        ax.plot(x, y, label=label, marker="o" if len(x) <= 12 else None)
    for i, (label, y) in enumerate((hlines or {}).items()):
        ax.axhline(y, color=f"C{i}" if len(hlines) > 1 else "black", linestyle="--", linewidth=1, label=label)
    if logx:
        ax.set_xscale("log")
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.set_title(title)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return Path(path)
