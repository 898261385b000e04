"""Command line of geom.

``python -m geom warmup [--all]`` compiles and caches the kernels ahead of first use;
``python -m geom sample MESH... --points N --out DIR`` writes signed-distance samples.
"""

import argparse
import os
import sys


def main(argv=None):
    parser = argparse.ArgumentParser(
        prog="python -m geom",
        description="geom's command line: compile the kernels ahead of first use (warmup), "
        "or write signed-distance samples of mesh files (sample).",
    )
    commands = parser.add_subparsers(dest="command", required=True)
    sample = commands.add_parser(
        "sample",
        help="signed-distance samples of mesh files, one .npz each, on a Dask cluster",
    )
    sample.add_argument("meshes", nargs="+", help="mesh files (any format trimesh reads)")
    sample.add_argument("--points", type=int, default=100_000, help="samples per mesh")
    sample.add_argument("--out", required=True, help="output folder")
    sample.add_argument("--seed", type=int, default=0, help="base seed")
    sample.add_argument(
        "--scheduler", default=None,
        help="address of a running Dask scheduler (default: start a LocalCluster)",
    )
    warmup = commands.add_parser(
        "warmup", help="compile and cache every kernel (for container images and CI)"
    )
    warmup.add_argument("--all", action="store_true",
                        help="also the trees, predicates, level sets and the simulator")
    warmup.add_argument("--quiet", action="store_true", help="no progress bar")
    args = parser.parse_args(argv)
    if args.command == "warmup":
        from ._warmup import warmup as run_warmup

        count = run_warmup(full=args.all, progress=not args.quiet)
        print(f"{count} cases compiled and cached")
        return 0
    if args.points < 1:
        parser.error(f"--points must be >= 1, got {args.points}")
    if os.path.exists(args.out) and not os.path.isdir(args.out):
        parser.error(f"--out {args.out!r} is a file; give a folder (created if missing)")

    from .dask import sample_signed_distance

    client = None
    if args.scheduler:
        from distributed import Client

        client = Client(args.scheduler)
    try:
        report = sample_signed_distance(
            args.meshes, args.points, args.out, client=client, seed=args.seed
        )
    finally:
        if client is not None:
            client.close()
    print(
        f"{len(report['done'])} sampled, {len(report['skipped'])} already done, "
        f"{len(report['failed'])} failed"
    )
    for path, reason in report["failed"]:
        print(f"  failed: {path}: {reason}", file=sys.stderr)
    return 1 if report["failed"] else 0


if __name__ == "__main__":
    sys.exit(main())
