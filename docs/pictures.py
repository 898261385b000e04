"""Draw the pictures of the documentation: each shape kind's signed distance on a slice.

Run from the repository root: ``python docs/pictures.py`` (writes ``docs/images/*.png``).
The pictures are made by the library's own queries: the colours are
``shape.signed_distance`` on the plane z = 0 (blue inside, red outside), the black
line is the surface (distance 0), and the arrows are ``shape.normal`` on a coarse grid.
"""

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

import geom  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / "docs" / "images"


def _torus(points):
    ring = np.hypot(points[:, 0], points[:, 1]) - 0.8
    return np.hypot(ring, points[:, 2]) - 0.3


def shapes():
    rng = np.random.default_rng(3)
    sphere = geom.Sphere([0, 0, 0], 0.9)
    box = geom.Box([0, 0, 0], [0.8, 0.5, 0.5],
                   rotation=[[np.cos(0.4), -np.sin(0.4), 0], [np.sin(0.4), np.cos(0.4), 0],
                             [0, 0, 1]])
    heights = 0.3 * np.sin(np.linspace(0, 3 * np.pi, 24))[:, None] * np.ones((1, 24))
    return {
        "plane": geom.Plane([0, -0.2, 0], [0.3, 1, 0]),
        "sphere": sphere,
        "box": box,
        "cylinder": geom.Cylinder([-0.8, -0.5, 0], [0.6, 0.7, 0], 0.35),
        "capsule": geom.Capsule([-0.8, -0.5, 0], [0.6, 0.7, 0], 0.35),
        # y is up: the slice z = 0 is a vertical cut through the terrain.
        "heightfield": geom.Heightfield(heights + 0.05 * rng.standard_normal((24, 24)),
                                        spacing=(1.6 / 23, 1.6 / 23), origin=(-0.8, -0.3, -0.8)),
        "mesh": geom.TriangleMesh.load(ROOT / "fixtures" / "bunny.ply"),
        "implicit": geom.Implicit(_torus, bounds=([-1.2] * 3, [1.2] * 3)),
        "csg": geom.difference(box, geom.Sphere([0.5, 0.3, 0], 0.45)),
        "levelset": geom.LevelSet.from_shape(
            geom.union(sphere, geom.Sphere([0.7, 0.6, 0], 0.4)), ([-1.3] * 3, [1.3] * 3), 0.1
        ),
    }


def draw(name, shape, extent=1.3):
    n = 240
    u = np.linspace(-extent, extent, n)
    a, b = np.meshgrid(u, u)
    points = np.column_stack([a.ravel(), b.ravel(), np.zeros(a.size)])
    sdf = shape.signed_distance(points).reshape(n, n)
    limit = np.percentile(np.abs(sdf), 95)
    figure, axes = plt.subplots(figsize=(4, 4), dpi=100)
    axes.imshow(sdf, origin="lower", extent=(-extent, extent, -extent, extent),
                cmap="RdBu_r", vmin=-limit, vmax=limit)
    axes.contour(a, b, sdf, levels=[0.0], colors="black", linewidths=1.5)
    axes.contour(a, b, sdf, levels=np.linspace(-limit, limit, 13), colors="grey",
                 linewidths=0.4)
    coarse = np.linspace(-extent * 0.9, extent * 0.9, 13)
    ca, cb = np.meshgrid(coarse, coarse)
    grid = np.column_stack([ca.ravel(), cb.ravel(), np.zeros(ca.size)])
    normals = shape.normal(grid)
    axes.quiver(grid[:, 0], grid[:, 1], normals[:, 0], normals[:, 1], scale=25, width=0.004)
    axes.set_title(f"{name}: signed distance at z = 0")
    axes.set_xticks([])
    axes.set_yticks([])
    figure.tight_layout()
    figure.savefig(OUT / f"{name}.png")
    plt.close(figure)


def main():
    OUT.mkdir(parents=True, exist_ok=True)
    for name, shape in shapes().items():
        if name == "mesh":
            # The bunny is about 0.15 units across: scale the slice to it.
            lower, upper = shape.bounds()
            centre = (lower + upper) / 2
            shape = geom.TriangleMesh((shape.vertices - centre) * (2.0 / (upper - lower).max()),
                                      shape.faces)
        draw(name, shape)
        print(OUT / f"{name}.png")


if __name__ == "__main__":
    main()
