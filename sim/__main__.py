"""Command line: ``python -m sim demo [NAME ...] [--out DIR] [--quick]``.

With no arguments ``python -m sim`` prints its help. The ``geomsim-demo`` script is
the ``demo`` command on its own: ``geomsim-demo [NAME ...] [--out DIR] [--quick]``.
"""

import argparse
import sys

__all__ = ["main", "demo_main"]

_DESCRIPTION = "Particle simulations with geom colliders: run the demos and write their pictures."


def _add_demo_arguments(parser, names):
    parser.add_argument("names", nargs="*", metavar="NAME",
                        help=f"demos to run ({', '.join(names)}); all when omitted")
    parser.add_argument("--out", default="demo-output",
                        help="output folder (default: %(default)s)")
    parser.add_argument("--quick", action="store_true", help="fewer particles and steps")
    parser.add_argument("--quiet", action="store_true", help="no progress bars")


def _run_demos(parser, args):
    from .demo import DEMOS, run

    for name in args.names:
        if name not in DEMOS:
            parser.error(f"unknown demo {name!r}; choose from {', '.join(DEMOS)}")
    for path in run(args.names, args.out, quick=args.quick, quiet=args.quiet):
        print(path)
    return 0


def main(argv=None):
    """Entry point of ``python -m sim``; returns the exit status."""
    from .demo import DEMOS

    parser = argparse.ArgumentParser(prog="python -m sim", description=_DESCRIPTION)
    commands = parser.add_subparsers(dest="command", metavar="COMMAND")
    demo = commands.add_parser("demo", help="run demos and write their pictures",
                               description=_DESCRIPTION)
    _add_demo_arguments(demo, DEMOS)
    argv = list(sys.argv[1:] if argv is None else argv)
    args = parser.parse_args(argv)
    if args.command is None:
        parser.print_help()
        return 0
    return _run_demos(demo, args)


def demo_main(argv=None):
    """Entry point of the ``geomsim-demo`` script; returns the exit status."""
    from .demo import DEMOS

    parser = argparse.ArgumentParser(prog="geomsim-demo", description=_DESCRIPTION)
    _add_demo_arguments(parser, DEMOS)
    return _run_demos(parser, parser.parse_args(sys.argv[1:] if argv is None else argv))


if __name__ == "__main__":
    sys.exit(main())
