"""The `ferl` command line: `ferl demo` (more subcommands arrive with training and analysis)."""

from __future__ import annotations

import argparse
import sys


def main(argv=None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    ap = argparse.ArgumentParser(prog="ferl", description="ferl_drake command line")
    sub = ap.add_subparsers(dest="command", required=True)
    sub.add_parser("demo", help="feedforward-only simulations, hung and on the ground",
                   add_help=False)
    args, rest = ap.parse_known_args(argv)
    if args.command == "demo":
        from ferl_drake import demo

        demo.main(rest)
    return 0


if __name__ == "__main__":
    sys.exit(main())
