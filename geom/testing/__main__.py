"""Command line: ``python -m geom.testing crosscheck PEER MESH``.

Cross-checks a peer library's query (``trimesh.contains``, ``open3d.cast_rays``, ...; see
``python -m geom.testing peers``) on a mesh file against the exact oracles of
:mod:`geom.testing.oracles`, and prints the report. The inputs are points (or segments)
drawn to be hard for the mesh (:func:`geom.testing.strategies.points_near`,
:func:`~geom.testing.strategies.segments_through_features`; needs hypothesis) and as many
uniform ones in the mesh's bounding box grown by a tenth.

Exit status: 0 when the peer agrees everywhere, 1 when it disagrees, 2 on bad usage
(unknown peer, missing library, unreadable mesh).
"""

import argparse
import sys

import numpy as np


def _inputs(mesh, query, n, seed):
    from .crosscheck import QUERIES, draw

    rng = np.random.default_rng(seed)
    lower, upper = mesh.bounds()
    margin = 0.1 * (upper - lower) + 1e-3
    kind = QUERIES[query][1]

    def uniform(k):
        return rng.uniform(lower - margin, upper + margin, (k, 3))

    hard = n // 2
    try:
        from . import strategies
    except ImportError:
        hard = 0
    if kind == "points":
        points = [uniform(n - hard)]
        if hard:
            points.append(np.array(draw(strategies.points_near(mesh), hard, seed)).reshape(-1, 3))
        return np.concatenate(points)
    starts, ends = [uniform(n - hard)], [uniform(n - hard)]
    if hard:
        pairs = draw(strategies.segments_through_features(mesh), hard, seed)
        starts.append(np.array([s for s, _ in pairs]).reshape(-1, 3))
        ends.append(np.array([e for _, e in pairs]).reshape(-1, 3))
    return np.concatenate(starts), np.concatenate(ends)


def _parser():
    parser = argparse.ArgumentParser(prog="python -m geom.testing",
                                     description="Cross-check geometry code against exact "
                                                 "oracles.")
    commands = parser.add_subparsers(dest="command", required=True)
    check = commands.add_parser("crosscheck", help="compare a peer's query with the exact answer")
    check.add_argument("peer", help="peer query, e.g. trimesh.contains (see the 'peers' command)")
    check.add_argument("mesh", help="mesh file (any format trimesh reads)")
    check.add_argument("-n", "--inputs", type=int, default=200,
                       help="number of points or segments (default 200)")
    check.add_argument("--seed", type=int, default=0, help="seed of the inputs (default 0)")
    check.add_argument("--tolerance", type=float, default=None,
                       help="allowed absolute error (default 0 for contains, 1e-9 times the "
                            "mesh's size for distances and hits)")
    check.add_argument("--worst", type=int, default=5, help="worst cases to print (default 5)")
    commands.add_parser("peers", help="list the peer queries and whether they are installed")
    return parser


def main(argv=None):
    """Run the command line; returns the exit status."""
    import geom

    from .crosscheck import PEERS, crosscheck, peer

    args = _parser().parse_args(argv)
    if args.command == "peers":
        import importlib.util

        for name, (module, query, _, _) in PEERS.items():
            found = importlib.util.find_spec(module) is not None
            print(f"{name:26s} {query:16s} {'installed' if found else 'not installed'}")
        return 0
    if args.inputs < 1:
        print("--inputs must be at least 1", file=sys.stderr)
        return 2
    try:
        mesh = geom.TriangleMesh.load(args.mesh)
    except (OSError, ValueError) as error:
        print(f"cannot read mesh {args.mesh!r}: {error}", file=sys.stderr)
        return 2
    try:
        function, query, sign = peer(args.peer, mesh)
    except (ValueError, ImportError) as error:
        print(f"peer {args.peer!r}: {error}", file=sys.stderr)
        return 2
    tolerance = args.tolerance
    if tolerance is None:
        size = float(np.max(mesh.bounds()[1] - mesh.bounds()[0]))
        tolerance = 0.0 if query == "contains" else 1e-9 * max(size, 1.0)
    try:
        report = crosscheck(function, query, mesh, _inputs(mesh, query, args.inputs, args.seed),
                            tolerance=tolerance, sign=sign, worst=args.worst, name=args.peer)
    except ValueError as error:
        print(f"crosscheck: {error}", file=sys.stderr)
        return 2
    print(report)
    return 0 if report.ok else 1


if __name__ == "__main__":
    sys.exit(main())
