"""Command line: ``python -m sim demo [NAME ...] [--out DIR] [--quick]``."""

import argparse
import sys

__all__ = ["main"]


def main(argv=None):
    """Entry point of ``python -m sim`` and the ``geomsim-demo`` script."""
    from .demo import DEMOS, run

    parser = argparse.ArgumentParser(prog="python -m sim", description=__doc__)
    commands = parser.add_subparsers(dest="command")
    demo = commands.add_parser("demo", help="run demos and write their pictures")
    demo.add_argument("names", nargs="*", metavar="NAME",
                      help=f"demos to run ({', '.join(DEMOS)}); all when omitted")
    demo.add_argument("--out", default="demo-output", help="output folder (default: %(default)s)")
    demo.add_argument("--quick", action="store_true", help="fewer particles and steps")
    demo.add_argument("--quiet", action="store_true", help="no progress bars")
    argv = list(sys.argv[1:] if argv is None else argv)
    if not argv or argv[0] not in ("demo", "-h", "--help"):
        argv = ["demo", *argv]  # the geomsim-demo script: demo is the only command
    args = parser.parse_args(argv)
    for name in args.names:
        if name not in DEMOS:
            parser.error(f"unknown demo {name!r}; choose from {', '.join(DEMOS)}")
    for path in run(args.names, args.out, quick=args.quick, quiet=args.quiet):
        print(path)
    return 0


if __name__ == "__main__":
    sys.exit(main())
