"""Draws the FERL diagrams (Drake's GetGraphvizString) to PNGs; needs graphviz's `dot`."""

from __future__ import annotations

import argparse
import subprocess
from pathlib import Path

from ferl_drake.diagram import build_diagram, hold_still_feedback


def draw(fd, path: Path) -> None:
    dot = fd.diagram.GetGraphvizString(max_depth=1)
    subprocess.run(["dot", "-Tpng", "-Gdpi=70", "-o", str(path)], input=dot.encode(),
                   check=True)
    print(f"wrote {path}")


def main():
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--out", default="docs/figures/diagram.png",
                    help="the env's diagram; the closed-loop one goes beside it")
    args = ap.parse_args()
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    draw(build_diagram("ferl_varied"), out)
    draw(build_diagram("ferl_varied", feedback=hold_still_feedback("ferl_varied")),
         out.with_name(out.stem + "_closed_loop.png"))


if __name__ == "__main__":
    main()
