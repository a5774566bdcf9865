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


def write_doc_blocks(path: str | Path, blocks: dict[str, str], title: str = "") -> None:
    """Replaces the text between ``<!-- KEY:begin -->`` and ``<!-- KEY:end -->`` in a doc with
    each block's body (appending the markers when missing; a new doc starts with `title`);
    the prose around them is the author's and stays. One atomic write."""
    path = Path(path)
    text = path.read_text() if path.is_file() else title
    for key, body in blocks.items():
        begin, end = f"<!-- {key}:begin -->", f"<!-- {key}:end -->"
        block = f"{begin}\n{body}\n{end}"
        if begin in text and end in text:
            text = text[: text.index(begin)] + block + text[text.index(end) + len(end):]
        else:
            text = text.rstrip("\n") + "\n\n" + block + "\n"
    atomic.write_text(path, text)
