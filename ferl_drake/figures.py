"""Figure output shared by the demo and the gait report."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt

from ferl_drake import atomic


def save_figure(fig, path: str | Path, dpi: int = 100) -> None:
    """Atomic PNG write (ferl_drake.atomic), then closes the figure."""
    try:
        with atomic.atomic_path(path) as tmp:
            fig.savefig(tmp, dpi=dpi, format=Path(path).suffix.lstrip(".") or "png")
    finally:
        plt.close(fig)
