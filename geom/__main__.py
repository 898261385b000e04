"""Command line: ``python -m geom sample MESH... --points N --out DIR``."""

import argparse
import sys


def main(argv=None):
    parser = argparse.ArgumentParser(prog="python -m geom", description=__doc__)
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
    args = parser.parse_args(argv)
    if args.points < 1:
        parser.error(f"--points must be >= 1, got {args.points}")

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
    return 1 if report["failed"] and not report["done"] and not report["skipped"] else 0


if __name__ == "__main__":
    sys.exit(main())
