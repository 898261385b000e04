"""Where are trimesh, Open3D and geom wrong? Cross-check them against exact answers.

Run from the repository: ``python examples/crosscheck_peers.py`` (add ``--inputs 400`` for
more). For each peer query and each test mesh, :func:`geom.testing.crosscheck` compares the
peer's answers with the exact oracles of :mod:`geom.testing.oracles` on inputs drawn to be
hard for the mesh (points on, one ulp off and near its faces, edges and vertices; segments
through vertices, along edges and in faces' planes) plus uniform ones, and prints how many
disagree, the worst cases and the minimal failing example hypothesis's shrinking found.
The same run on geom itself shows zero disagreements.

Needs hypothesis and manifold3d (``pip install geomsim[testing]``); trimesh is a dependency
of geom; Open3D (``pip install open3d``) is used when installed.
"""

import argparse
import importlib.util
from pathlib import Path

import numpy as np

import geom
from geom.testing import crosscheck, meshes, peer
from geom.testing import strategies as gst
from geom.testing.crosscheck import QUERIES, draw

FIXTURES = Path(__file__).resolve().parent.parent / "fixtures"


def test_meshes():
    """(name, mesh): closed ones with many edge and vertex hits, and open fixtures."""
    yield "grid cube [0, 2]^3 (closed, integer)", geom.TriangleMesh(*meshes.grid_cube(2))
    yield "cone, 9 sides (closed, +x ray along an edge)", geom.TriangleMesh(*meshes.cone(9))
    yield "manifold3d CSG (closed)", geom.TriangleMesh(*meshes.manifold_solid(3))
    # two_objects.obj and shared.STL: every edge used an even number of times (parity)
    yield "fixtures/two_objects.obj (edge-closed)", geom.TriangleMesh.load(
        FIXTURES / "two_objects.obj")
    yield "fixtures/shared.STL (edge-closed)", geom.TriangleMesh.load(FIXTURES / "shared.STL")
    yield "fixtures/bunny.ply (open)", geom.TriangleMesh.load(FIXTURES / "bunny.ply")


def inputs(mesh, query, n, seed):
    """Half hard inputs from geom.testing.strategies, half uniform in the grown box."""
    rng = np.random.default_rng(seed)
    lower, upper = mesh.bounds()
    margin = 0.1 * (upper - lower) + 1e-3

    def uniform(k):
        return rng.uniform(lower - margin, upper + margin, (k, 3))

    if QUERIES[query][1] == "points":
        hard = np.array(draw(gst.points_near(mesh), n // 2, seed))
        return np.concatenate([hard, uniform(n - len(hard))])
    pairs = draw(gst.segments_through_features(mesh), n // 2, seed)
    starts = np.concatenate([np.array([s for s, _ in pairs]), uniform(n - len(pairs))])
    ends = np.concatenate([np.array([e for _, e in pairs]), uniform(n - len(pairs))])
    return starts, ends


PEERS = ["trimesh.contains", "trimesh.ray", "open3d.occupancy", "open3d.cast_rays",
         "geom.contains", "geom.intersect_segments"]


def main(argv=None):
    """Run every installed peer on every test mesh; returns ``[(peer, mesh, wrong, n)]``."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n", 1)[0])
    parser.add_argument("--inputs", type=int, default=200, help="inputs per mesh and peer")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args(argv)
    summary = []
    for peer_name in PEERS:
        module = peer_name.split(".")[0]
        if importlib.util.find_spec(module) is None:
            print(f"== {peer_name}: {module} is not installed, skipped\n")
            continue
        for mesh_name, mesh in test_meshes():
            try:
                function, query, sign = peer(peer_name, mesh)
            except ImportError as error:  # installed but not importable (a missing library)
                print(f"== {peer_name}: cannot import {module} ({error}), skipped\n")
                break
            size = float(np.max(mesh.bounds()[1] - mesh.bounds()[0]))
            # contains must be exact; hit points may be off by rounding (1e-9 of the size)
            tolerance = 0.0 if query == "contains" else 1e-9 * size
            report = crosscheck(function, query, mesh, inputs(mesh, query, args.inputs,
                                                              args.seed),
                                tolerance=tolerance, sign=sign, name=peer_name, worst=3)
            print(f"== {peer_name} on {mesh_name}\n{report}\n")
            summary.append((peer_name, mesh_name, report.disagreements, report.n))
    print("summary: disagreements with the exact answer")
    for peer_name, mesh_name, wrong, n in summary:
        print(f"  {peer_name:24s} {mesh_name:46s} {wrong:4d} of {n}")
    return summary


if __name__ == "__main__":
    main()
