"""What the claims' figure hooks share: the first trial's quantities, and a line plot written
as a PDF (matplotlib, non-interactive backend)."""

from __future__ import annotations

import os

__all__ = ["first_quantities", "line_figure"]


def first_quantities(records):
    """The ``quantities`` of the first record that has an outcome, or ``None``."""
    for record in records:
        if record.get("outcome"):
            return record["outcome"]["quantities"]
    return None


def line_figure(
    directory, filename, lines, xlabel, ylabel, *, log_x=False, log_y=False, size=(3.6, 2.8)
):
    """One panel of ``lines``, each ``(x, y, label, style)`` with ``style`` a dict of
    matplotlib keywords, saved as ``directory/filename``; returns ``[path]``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=size)
    for x, y, label, style in lines:
        ax.plot(x, y, label=label, **{"lw": 1.2, **style})
    if log_x:
        ax.set_xscale("log")
    if log_y:
        ax.set_yscale("log")
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.legend(fontsize=7)
    fig.tight_layout()
    path = os.path.join(directory, filename)
    fig.savefig(path)
    plt.close(fig)
    return [path]
