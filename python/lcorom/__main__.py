"""Command line: `python -m lcorom paper|wing --out DIR [--quick]` (also the console script `lcorom`)."""

from __future__ import annotations

import argparse
import sys


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="lcorom", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True)
    paper = sub.add_parser("paper", help="reproduce the paper's figures and numbers")
    paper.add_argument("--out", default="paper-out", help="output directory")
    paper.add_argument("--quick", action="store_true", help="coarser, faster version")
    wing = sub.add_parser("wing", help="report on the Goland wing: convergence, root locus, LCOs, cost")
    wing.add_argument("--out", default="wing-out", help="output directory")
    wing.add_argument("--quick", action="store_true", help="small N, faster version")
    args = parser.parse_args(argv)
    if args.command == "paper":
        from . import paper as paper_module

        return paper_module.run(args.out, args.quick)
    if args.command == "wing":
        from . import wing_report

        return wing_report.run(args.out, args.quick)
    return 2


if __name__ == "__main__":
    sys.exit(main())
