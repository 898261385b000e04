"""Demos behind ``python -m sim demo NAME --out DIR``.

- ``stability``: a stiff, tensioned spring chain stepped by all four methods at
  the same dt; energy against time (log scale) and the final shapes (PNG).
- ``terrain``: particles raining onto a heightfield made from
  ``fixtures/terrain.png``, bouncing off a sphere and the fandisk mesh: an
  animated GIF and a final-frame PNG (an orthographic view; particles hidden
  behind objects are found with ``intersect_segments`` towards the camera).
- ``stream``: a first-order swirl streaming particles around obstacles with
  :func:`sim.avoid` (PNG of trajectories).

Every demo is deterministic (fixed seeds) and has a ``quick`` mode with fewer
particles and steps (used by the tests).
"""

from pathlib import Path

import numpy as np

import geom

from .collide import Collider, avoid
from .forces import Drag, Gravity, Springs
from .integrators import METHODS, step
from .state import FirstOrder, SecondOrder, State

__all__ = ["DEMOS", "run", "stability", "terrain", "stream", "FIXTURES"]

FIXTURES = Path(__file__).resolve().parent.parent / "fixtures"
SEED = 20261214


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _progress(total, description, quiet):
    from tqdm import tqdm

    return tqdm(total=total, desc=description, unit="step", disable=quiet, leave=False)


# ---- stability --------------------------------------------------------------------------

_LABELS = {
    "forward_euler": "forward Euler",
    "symplectic_euler": "symplectic Euler",
    "backward_euler": "backward Euler (Newton)",
    "simplified_backward_euler": "simplified backward Euler (one solve)",
}
_COLOURS = {
    "forward_euler": "#d62728",
    "symplectic_euler": "#1f77b4",
    "backward_euler": "#2ca02c",
    "simplified_backward_euler": "#ff7f0e",
}


def stability(out, quick=False, quiet=False):
    """Energy of a stiff spring chain under the four integrators; writes ``stability.png``.

    The chain has 30 free unit masses between two pinned ends, springs of
    stiffness 1e4 and rest length 80% of the spacing (so it is under tension
    and vibrates sideways too), plucked sideways. The plot shows the vibration
    energy (kinetic plus elastic energy above that of the straight chain). At
    dt = 0.009 the stiffest mode has omega dt ~ 1.8: forward Euler multiplies
    that mode's energy by 1 + (omega dt)^2 per step, symplectic Euler (stable
    for omega dt < 2) keeps a bounded modified energy, and both backward
    methods damp.
    """
    plt = _pyplot()
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    n_free, k, dt = 30, 1.0e4, 0.009
    steps = 40 if quick else 700
    count = n_free + 2
    spacing = 1.0 / (count - 1)
    x = np.zeros((count, 3))
    x[:, 0] = spacing * np.arange(count)
    s = x[:, 0]
    x[:, 1] = 0.1 * np.minimum(s / 0.3, (1 - s) / 0.7)  # a pluck at 30%
    rng = np.random.default_rng(SEED)
    x[1:-1] += rng.normal(scale=1e-4, size=(n_free, 3))  # excite the stiff modes a little
    mass = np.ones(count)
    mass[[0, -1]] = np.inf
    pairs = np.stack([np.arange(count - 1), np.arange(1, count)], axis=1)
    springs = Springs(pairs, k, 0.8 * spacing)
    system = SecondOrder([springs])

    straight = x.copy()
    straight[:, 1:] = 0.0
    tension = springs.energy(straight)  # stored in the straight chain at rest

    def energy(state):  # vibration energy: kinetic + elastic above the straight chain's
        return state.kinetic_energy() + springs.energy(state.x) - tension

    initial = State(x, mass=mass)
    e0 = energy(initial)
    curves, finals, newton = {}, {}, []
    with _progress(steps * len(METHODS), "stability", quiet) as bar:
        for method in METHODS:
            state, times, energies = initial, [0.0], [e0]
            for _ in range(steps):
                state = step(system, state, dt, method)
                bar.update(1)
                e = energy(state)
                if not np.isfinite(e) or e > 1e12 * e0:
                    times.append(state.t)
                    energies.append(1e12 * e0)
                    break
                if method == "backward_euler":
                    newton.append(state.iterations)
                times.append(state.t)
                energies.append(e)
            bar.update(steps - (len(times) - 1))
            curves[method] = (np.array(times), np.array(energies) / e0)
            finals[method] = state.x if np.all(np.isfinite(state.x)) else None

    fig, (ax, shapes) = plt.subplots(1, 2, figsize=(12, 4.8), width_ratios=(1.35, 1),
                                     layout="constrained")
    for method in METHODS:
        times, energies = curves[method]
        ax.semilogy(times, energies, color=_COLOURS[method], lw=2, label=_LABELS[method])
        if energies[-1] >= 1e12:
            ax.annotate("blows up", (times[-1], energies[-1]), xytext=(8, -4),
                        textcoords="offset points", color=_COLOURS[method])
    ax.set_ylim(1e-3, 3e12)
    ax.set_xlabel("time")
    ax.set_ylabel("vibration energy / initial")
    ax.set_title(f"stiff spring chain, k = {k:g}, dt = {dt}: "
                 f"$\\omega_{{max}}\\,dt$ = {2 * np.sqrt(k) * dt:.2f}")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(loc="center right")
    if newton:
        ax.text(0.02, 0.03, f"Newton: {np.mean(newton):.1f} iterations per step on average",
                transform=ax.transAxes, fontsize=9, color=_COLOURS["backward_euler"])
    offset = 0.0
    shapes.plot(initial.x[:, 0], initial.x[:, 1], "-o", color="0.6", ms=3, label="initial")
    for method in METHODS:
        offset -= 0.25
        final = finals[method]
        if final is None or np.abs(final).max() > 10:
            shapes.text(0.5, offset, f"{_LABELS[method]}: blown up", ha="center",
                        color=_COLOURS[method])
            continue
        shapes.plot(final[:, 0], final[:, 1] + offset, "-o", ms=3, color=_COLOURS[method],
                    label=_LABELS[method])
    shapes.set_title(f"chain at t = {steps * dt:.2f} (offset for clarity)")
    shapes.set_yticks([])
    shapes.set_xlabel("x")
    fig.savefig(out / "stability.png", dpi=100)
    plt.close(fig)
    return [out / "stability.png"]


# ---- terrain --------------------------------------------------------------------------------


def _camera(azimuth, elevation):
    """Orthographic camera axes ``(right, up, forward)`` (forward points into the scene)."""
    a, e = np.radians(azimuth), np.radians(elevation)
    forward = -np.array([np.cos(e) * np.cos(a), np.sin(e), np.cos(e) * np.sin(a)])
    right = np.cross(forward, [0.0, 1.0, 0.0])
    right /= np.linalg.norm(right)
    up = np.cross(right, forward)
    return right, up, forward


def _heightfield_triangles(field, stride):
    """Triangles ``(m, 3, 3)`` of a heightfield's surface on every ``stride``-th node."""
    xs, zs, ys = field.xs[::stride], field.zs[::stride], field.ys[::stride, ::stride]
    gx, gz = np.meshgrid(xs, zs, indexing="ij")
    nodes = np.stack([gx, ys, gz], axis=-1)
    a, b = nodes[:-1, :-1], nodes[1:, :-1]
    c, d = nodes[1:, 1:], nodes[:-1, 1:]
    first = np.stack([a, c, b], axis=-2).reshape(-1, 3, 3)
    second = np.stack([a, d, c], axis=-2).reshape(-1, 3, 3)
    return np.concatenate([first, second])


def _shade(triangles, colours, light):
    """Lambert shading of ``colours (m, 4)`` with the triangles' facing normals."""
    normals = np.cross(triangles[:, 1] - triangles[:, 0], triangles[:, 2] - triangles[:, 0])
    normals /= np.maximum(np.linalg.norm(normals, axis=1), 1e-300)[:, None]
    if normals.shape[0] and normals[:, 1].mean() < 0:
        normals = -normals
    lambert = np.abs(normals @ light)
    shaded = colours.copy()
    shaded[:, :3] *= (0.35 + 0.65 * lambert)[:, None]
    return np.clip(shaded, 0, 1)


def _render_background(plt, triangles, colours, camera, limits, size, dpi=100):
    """The triangles drawn back to front into an RGBA image of ``size`` pixels."""
    from matplotlib.collections import PolyCollection

    right, up, forward = camera
    depth = triangles.mean(axis=1) @ forward
    order = np.argsort(-depth)
    flat = np.stack([triangles @ right, triangles @ up], axis=-1)[order]
    fig = plt.figure(figsize=(size[0] / dpi, size[1] / dpi), dpi=dpi)
    ax = fig.add_axes([0, 0, 1, 1])
    ax.set_axis_off()
    fig.patch.set_facecolor("#0d1117")
    ax.add_collection(PolyCollection(flat, facecolors=colours[order], edgecolors=colours[order],
                                     linewidths=0.3, antialiased=True))
    ax.set_xlim(limits[0])
    ax.set_ylim(limits[1])
    fig.canvas.draw()
    image = np.asarray(fig.canvas.buffer_rgba()).copy()
    plt.close(fig)
    return image


def _visible(points, shapes, forward, reach):
    """``(n,) bool``: points not hidden from the camera by any shape."""
    hidden = np.zeros(points.shape[0], dtype=bool)
    towards = points - forward * reach
    for shape in shapes:
        hidden |= shape.intersect_segments(points, towards).hit
    return ~hidden


def terrain(out, quick=False, quiet=False):
    """Particles raining onto a heightfield, a sphere and a mesh; writes a GIF and a PNG."""
    plt = _pyplot()
    from matplotlib import colormaps
    from PIL import Image

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    image_path = FIXTURES / "terrain.png"
    mesh_path = FIXTURES / "fandisk.obj"
    for path in (image_path, mesh_path):
        if not path.exists():
            raise FileNotFoundError(f"the terrain demo needs {path}")
    size = 10.0
    with Image.open(image_path) as picture:
        pixels = picture.size[0]
    field = geom.Heightfield.from_image(image_path, spacing=size / (pixels - 1),
                                        height_scale=2.5)
    low, high = float(field.ys.min()), float(field.ys.max())

    def ground(x, z):
        return float(field.height(np.array([x]), np.array([z]))[0])

    sphere_xz = (2.8, 3.2)
    ball = geom.Sphere((sphere_xz[0], ground(*sphere_xz) + 0.9, sphere_xz[1]), 1.2)
    loaded = geom.TriangleMesh.load(mesh_path)
    vertices = np.asarray(loaded.vertices, dtype=float)
    faces = np.asarray(loaded.faces)
    lower, upper = vertices.min(axis=0), vertices.max(axis=0)
    scale = 3.0 / float((upper - lower).max())
    mesh_xz = (6.8, 6.3)
    centre = (lower + upper) / 2
    placed = (vertices - centre) * scale
    placed[:, 1] -= placed[:, 1].min()
    footprint = [ground(mesh_xz[0] + dx, mesh_xz[1] + dz) for dx in (-1, 0, 1) for dz in (-1, 0, 1)]
    placed += [mesh_xz[0], min(footprint) - 0.15, mesh_xz[1]]
    part = geom.TriangleMesh(placed, faces)
    colliders = [
        Collider(field, restitution=0.35, friction=0.4),
        Collider(ball, restitution=0.75, friction=0.1),
        Collider(part, restitution=0.55, friction=0.2),
    ]
    shapes = [c.shape for c in colliders]

    n = 300 if quick else 4000
    frames = 6 if quick else 60
    substeps = 2 if quick else 3
    dt = 0.02
    rng = np.random.default_rng(SEED)

    def spawn(count):
        x = np.column_stack([rng.uniform(0.3, size - 0.3, count),
                             rng.uniform(high + 1.0, high + 9.0, count),
                             rng.uniform(0.3, size - 0.3, count)])
        return x, rng.normal(scale=0.3, size=(count, 3))

    x, v = spawn(n)
    state = State(x, v)
    system = SecondOrder([Gravity((0.0, -9.81, 0.0)), Drag(0.02)])

    # Scene: shaded triangles of the terrain, the sphere and the mesh.
    camera = _camera(azimuth=-58.0, elevation=32.0)
    right, up, forward = camera
    terrain_triangles = _heightfield_triangles(field, 4 if quick else 2)
    heights = terrain_triangles[:, :, 1].mean(axis=1)
    earth = colormaps["gist_earth"]
    terrain_colours = earth(0.25 + 0.6 * (heights - low) / max(high - low, 1e-12))
    import trimesh

    globe = trimesh.creation.icosphere(subdivisions=2 if quick else 3)
    ball_triangles = np.asarray(globe.vertices)[np.asarray(globe.faces)] * ball.radius
    ball_triangles += ball.center
    part_triangles = placed[faces]
    triangles = np.concatenate([terrain_triangles, ball_triangles, part_triangles])
    colours = np.concatenate([
        terrain_colours,
        np.tile([0.55, 0.68, 0.85, 1.0], (ball_triangles.shape[0], 1)),
        np.tile([0.93, 0.55, 0.35, 1.0], (part_triangles.shape[0], 1)),
    ])
    light = np.array([-0.4, 0.85, -0.35])
    colours = _shade(triangles, colours, light / np.linalg.norm(light))
    corners = np.array([[0, low, 0], [size, low, 0], [0, low, size], [size, low, size],
                        [0, high + 9, 0], [size, high + 9, 0], [0, high + 9, size],
                        [size, high + 9, size]], dtype=float)
    sx, sy = corners @ right, corners @ up
    pad = 0.03 * (sx.max() - sx.min())
    limits = ((sx.min() - pad, sx.max() + pad), (sy.min() - pad, sy.max() + pad))
    aspect = (limits[1][1] - limits[1][0]) / (limits[0][1] - limits[0][0])
    gif_size = (240 if quick else 480,) * 1
    gif_size = (gif_size[0], int(round(gif_size[0] * aspect)))
    png_size = (480 if quick else 960, int(round((480 if quick else 960) * aspect)))
    backgrounds = {s: _render_background(plt, triangles, colours, camera, limits, s)
                   for s in {gif_size, png_size}}
    reach = 4 * size + 20
    rain = colormaps["plasma"]

    def draw(state, size_px, marker):
        fig = plt.figure(figsize=(size_px[0] / 100, size_px[1] / 100), dpi=100)
        ax = fig.add_axes([0, 0, 1, 1])
        ax.set_axis_off()
        ax.imshow(backgrounds[size_px], extent=(*limits[0], *limits[1]), aspect="auto",
                  interpolation="nearest")
        p = state.x
        shown = _visible(p, shapes, forward, reach) & (p[:, 1] > low - 0.5)
        depth = p[shown] @ forward
        order = np.argsort(-depth)
        q = p[shown][order]
        tint = rain(np.clip((q[:, 1] - low) / (high + 9 - low), 0, 1) * 0.85 + 0.1)
        ax.scatter(q @ right, q @ up, s=marker, c=tint, linewidths=0)
        ax.set_xlim(limits[0])
        ax.set_ylim(limits[1])
        fig.text(0.02, 0.96, f"{state.n} particles   t = {state.t:.2f} s", color="white",
                 fontsize=8 * size_px[0] / 480, va="top", family="monospace")
        fig.canvas.draw()
        picture = Image.fromarray(np.asarray(fig.canvas.buffer_rgba())[:, :, :3].copy())
        plt.close(fig)
        return picture

    pictures = []
    with _progress(frames * substeps, "terrain", quiet) as bar:
        for _ in range(frames):
            for _ in range(substeps):
                state = step(system, state, dt, colliders=colliders)
                bar.update(1)
            fallen = state.x[:, 1] < low - 2.0
            if fallen.any():  # rain again from above
                x, v = state.x.copy(), state.v.copy()
                x[fallen], v[fallen] = spawn(int(fallen.sum()))
                state = State(x, v, t=state.t)
            pictures.append(draw(state, gif_size, 2.0 if quick else 3.0))
    gif = out / "terrain.gif"
    palette = [p.convert("P", palette=Image.Palette.ADAPTIVE, colors=128) for p in pictures]
    palette[0].save(gif, save_all=True, append_images=palette[1:], duration=60, loop=0,
                    optimize=False)
    png = out / "terrain.png"
    draw(state, png_size, 4.0 if quick else 6.0).save(png)
    return [gif, png]


# ---- stream ---------------------------------------------------------------------------------


def stream(out, quick=False, quiet=False):
    """A swirl streaming particles around obstacles with :func:`sim.avoid`; writes ``stream.png``.

    The field is a uniform stream with two vortices (a first-order system
    dx/dt = v(x));
    ``avoid`` removes the inward normal component near a sphere, a capsule and a
    rotated box, so the trajectories bend around them, and colliders keep every
    particle outside even with the explicit steps.
    """
    plt = _pyplot()
    from matplotlib import colormaps

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    obstacles = [
        geom.Sphere((1.15, 0.15, 0.0), 0.5),
        geom.Capsule((-1.4, 0.9, 0.0), (-0.9, 1.6, 0.0), 0.28),
        geom.Box((-0.4, -1.7, 0.0), (0.45, 0.25, 0.5),
                 rotation=np.array([[np.cos(0.5), -np.sin(0.5), 0], [np.sin(0.5), np.cos(0.5), 0],
                                    [0, 0, 1.0]])),
    ]

    vortices = np.array([[-0.2, -0.4, 1.4], [1.0, 1.7, -1.0]])  # (x, y, circulation)

    def swirl(x, t):
        # A uniform stream to +x plus two Lamb-Oseen-like vortices (smooth cores).
        v = np.zeros_like(x)
        v[:, 0] = 1.0
        for cx, cy, strength in vortices:
            dx, dy = x[:, 0] - cx, x[:, 1] - cy
            r2 = dx * dx + dy * dy
            swirl_speed = strength * (1.0 - np.exp(-r2 / 0.3)) / np.maximum(r2, 1e-12)
            v[:, 0] -= dy * swirl_speed
            v[:, 1] += dx * swirl_speed
        return v

    field = swirl
    for shape in obstacles:
        field = avoid(field, shape, thickness=0.25)
    system = FirstOrder(field)
    colliders = [Collider(shape) for shape in obstacles]
    rng = np.random.default_rng(SEED)
    count = 40 if quick else 160
    x = np.column_stack([rng.uniform(-4.2, -3.3, count), np.linspace(-3.0, 3.0, count),
                         np.zeros(count)])
    state = State(x)
    steps, dt = (60, 0.08) if quick else (900, 0.01)
    path = [state.x[:, :2]]
    with _progress(steps, "stream", quiet) as bar:
        for _ in range(steps):
            state = step(system, state, dt, "forward_euler", colliders=colliders)
            path.append(state.x[:, :2])
            bar.update(1)
    path = np.array(path)  # (steps + 1, count, 2)

    fig, ax = plt.subplots(figsize=(8, 8), layout="constrained")
    fig.patch.set_facecolor("#0d1117")
    ax.set_facecolor("#0d1117")
    from matplotlib.collections import LineCollection

    hues = colormaps["cool"](np.linspace(0.0, 1.0, count))
    for i in range(count):
        trail = path[:, i]
        segments = np.stack([trail[:-1], trail[1:]], axis=1)
        fade = np.linspace(0.2, 0.9, segments.shape[0])
        colour = np.tile(hues[i], (segments.shape[0], 1))
        colour[:, 3] = fade
        ax.add_collection(LineCollection(segments, colors=colour, linewidths=1.1))
    inside_frame = np.all(np.abs(path[-1]) < 3.2, axis=1)
    ax.scatter(path[-1, inside_frame, 0], path[-1, inside_frame, 1], s=10, c=hues[inside_frame],
               zorder=3, linewidths=0)
    grid = np.linspace(-3.2, 3.2, 400)
    gx, gy = np.meshgrid(grid, grid)
    plane = np.column_stack([gx.ravel(), gy.ravel(), np.zeros(gx.size)])
    for shape in obstacles:
        distance = shape.signed_distance(plane).reshape(gx.shape)
        ax.contourf(gx, gy, distance, levels=[-1e9, 0], colors=["#e8e3d3"], zorder=4)
        ax.contour(gx, gy, distance, levels=[0.25], colors=["#e8e3d3"], linewidths=0.6,
                   linestyles="dotted", alpha=0.6, zorder=4)
    ax.set_xlim(-3.2, 3.2)
    ax.set_ylim(-3.2, 3.2)
    ax.set_aspect("equal")
    ax.set_axis_off()
    ax.set_title("sim.avoid: a swirling stream around a sphere, a capsule and a box\n"
                 "(slices at z = 0; dotted: the avoid layer)", color="white", fontsize=11)
    target = out / "stream.png"
    fig.savefig(target, dpi=100, facecolor=fig.get_facecolor())
    plt.close(fig)
    return [target]


DEMOS = {"stability": stability, "terrain": terrain, "stream": stream}


def run(names=None, out="demo-output", quick=False, quiet=False):
    """Run the named demos (all when ``names`` is empty) into ``out``; return the files written."""
    names = list(names or DEMOS)
    unknown = [name for name in names if name not in DEMOS]
    if unknown:
        raise ValueError(f"unknown demo {unknown[0]!r}; choose from {sorted(DEMOS)}")
    written = []
    for name in names:
        written += DEMOS[name](out, quick=quick, quiet=quiet)
    return written
