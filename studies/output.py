"""Writing results: CSV tables, Markdown tables, and figures, one way for every study.

``figure(path)`` is the matplotlib preamble (the Agg backend, no display), done once:
matplotlib is imported only when a figure is drawn, which keeps it out of a command's
start-up.
"""

from __future__ import annotations

import csv
import threading
from contextlib import contextmanager
from pathlib import Path


def cell(value) -> str:
    """A value as a CSV cell: floats with 9 significant digits, None as empty."""
    if value is None:
        return ""
    return f"{value:.9g}" if isinstance(value, float) else str(value)


def write_csv(path: Path, columns: list[str], rows: list[dict]) -> None:
    """A CSV file with a header row; each row a dict (missing keys are empty cells)."""
    with Path(path).open("w", newline="") as handle:
        writer = csv.writer(handle)
        writer.writerow(columns)
        for row in rows:
            writer.writerow([cell(row.get(c)) for c in columns])


def markdown_table(header: list[str], rows: list[list], align: str | None = None) -> str:
    """A Markdown table.  ``align``: one character per column, "l" or "r" (default: first
    column left, the others right)."""
    align = align or "l" + "r" * (len(header) - 1)
    rule = ["---" if a == "l" else "---:" for a in align]
    lines = ["| " + " | ".join(header) + " |", "| " + " | ".join(rule) + " |"]
    lines += ["| " + " | ".join(str(c) for c in row) + " |" for row in rows]
    return "\n".join(lines)


def pyplot():
    """matplotlib.pyplot on the Agg backend (imported on first use)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def preload_pyplot() -> None:
    """Import matplotlib.pyplot in a thread of its own, while a run's work goes on (0.4-0.5 s
    of CPU that a learning run's or an evaluation's waiting main thread has to spare), so that
    its figures are drawn at once when it ends."""
    threading.Thread(target=pyplot, daemon=True, name="tauhil-pyplot").start()


@contextmanager
def figure(path: Path, dpi: int = 110, margins: dict | None = None, **subplots):
    """``with figure(path, nrows=2) as (fig, axes):`` draws, then saves to ``path`` and closes.

    ``margins``: fixed ``subplots_adjust`` fractions instead of tight_layout, which is
    most of a small figure's drawing time (a flight's plot: 0.2 of its 0.35 s)."""
    plt = pyplot()
    fig, axes = plt.subplots(**subplots)
    try:
        yield fig, axes
        if margins is None:
            fig.tight_layout()
        else:
            fig.subplots_adjust(**margins)
        fig.savefig(path, dpi=dpi)
    finally:
        plt.close(fig)
