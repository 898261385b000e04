"""Demos behind ``python -m sim demo NAME --out DIR``.

- ``stability``: a stiff, tensioned spring chain stepped by all four methods at
  the same dt; energy against time (log scale) and the final shapes (PNG).
- ``terrain``: particles raining onto a heightfield made from
  ``sim/data/terrain.png``, bouncing off a sphere and the fandisk mesh: an
  animated GIF and a final-frame PNG (an orthographic view; particles hidden
  behind objects are found with ``intersect_segments`` towards the camera).
- ``mixer``: particles under gravity in a closed container mesh, stirred by a
  rotating paddle mesh and pushed by a piston box mesh (moving colliders): an
  animated GIF and a final-frame PNG, and per frame the count of particles inside
  any collider (always 0).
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

__all__ = ["DEMOS", "run", "stability", "terrain", "stream", "mixer", "DATA"]

# The demos' inputs ship inside the package (copies of fixtures/terrain.png and
# fixtures/fandisk.obj; sources in fixtures/SOURCES.md), so an installed package runs them.
DATA = Path(__file__).resolve().parent / "data"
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


def _ray_cast(shapes, colours, camera, limits, depth_range, size, light, accept=None):
    """Render ``shapes`` by casting one segment per pixel with ``intersect_segments``.

    Each pixel's segment runs along the camera's forward axis through the whole
    scene; the nearest hit over all shapes is shaded with its normal (ambient +
    Lambert) and a shadow segment towards the light. ``colours`` is a list of
    callables ``colour(points (m, 3)) -> (m, 3) RGB``, one per shape;
    ``accept`` an optional list of callables ``accept(points) -> (m,) bool``
    (None entries accept every hit) that filter a shape's hits (used for the
    terrain's side walls). Only the first ``len(shapes) - extra`` shapes cast
    shadows, where extra counts the filtered ones.

    Returns an ``(height, width, 4)`` uint8 image (row 0 at the top).
    """
    right, up, forward = camera
    width, height = size
    (u0, u1), (v0, v1) = limits
    us = u0 + (np.arange(width) + 0.5) * (u1 - u0) / width  # pixel centres
    vs = v0 + (np.arange(height) + 0.5) * (v1 - v0) / height
    gu, gv = np.meshgrid(us, vs[::-1])
    plane = gu.reshape(-1, 1) * right + gv.reshape(-1, 1) * up
    starts = plane + depth_range[0] * forward
    ends = plane + depth_range[1] * forward
    best_t = np.full(starts.shape[0], np.inf)
    which = np.full(starts.shape[0], -1)
    normal = np.zeros_like(starts)
    accept = accept or [None] * len(shapes)
    for index, shape in enumerate(shapes):
        hits = shape.intersect_segments(starts, ends)
        closer = hits.hit & (hits.t < best_t)
        if accept[index] is not None and closer.any():
            rows = np.flatnonzero(closer)
            closer[rows[~accept[index](hits.point[rows])]] = False
        best_t[closer], which[closer], normal[closer] = hits.t[closer], index, hits.normal[closer]
    hit = which >= 0
    points = starts[hit] + best_t[hit, None] * (ends[hit] - starts[hit])
    normals = normal[hit]
    reach = depth_range[1] - depth_range[0]
    lit = np.ones(points.shape[0], dtype=bool)
    lifted = points + 1e-6 * reach * normals
    for shape, keep in zip(shapes, accept, strict=True):
        if keep is None:
            lit &= ~shape.intersect_segments(lifted, lifted + light * reach).hit
    base = np.empty((points.shape[0], 3))
    for index, colour in enumerate(colours):
        mine = which[hit] == index
        base[mine] = colour(points[mine])
    diffuse = np.maximum(normals @ light, 0.0) * lit
    halfway = light - forward
    halfway /= np.linalg.norm(halfway)
    shine = np.maximum(normals @ halfway, 0.0) ** 40 * lit
    rgb = base * (0.28 + 0.72 * diffuse)[:, None] + 0.25 * shine[:, None]
    image = np.empty((starts.shape[0], 4))
    sky = np.linspace(0.16, 0.04, height)[:, None].repeat(width, axis=1).reshape(-1)
    image[:, :3] = sky[:, None] * np.array([0.55, 0.7, 1.0])
    image[hit, :3] = rgb
    image[:, 3] = 1.0
    return (np.clip(image, 0, 1) * 255).astype(np.uint8).reshape(height, width, 4)


def _surface_mesh(field):
    """The heightfield's surface patch as an open ``geom.TriangleMesh`` (the same triangles:
    each cell split by its (i, k)-(i+1, k+1) diagonal), used for rendering only."""
    nx, nz = field.ys.shape
    gx, gz = np.meshgrid(field.xs, field.zs, indexing="ij")
    vertices = np.column_stack([gx.ravel(), field.ys.ravel(), gz.ravel()])
    node = np.arange(nx * nz).reshape(nx, nz)
    a, b, c, d = node[:-1, :-1], node[1:, :-1], node[1:, 1:], node[:-1, 1:]
    faces = np.concatenate([np.stack([a, d, c], -1).reshape(-1, 3),
                            np.stack([a, c, b], -1).reshape(-1, 3)])
    return geom.TriangleMesh(vertices, faces)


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
    image_path = DATA / "terrain.png"
    mesh_path = DATA / "fandisk.obj"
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

    # Put the mesh where the ground is flattest (deterministic), the sphere elsewhere.
    candidates = np.array([(cx, cz) for cx in np.linspace(2.5, 7.5, 11)
                           for cz in np.linspace(2.5, 7.5, 11)])
    ring = np.array([(dx, dz) for dx in (-1.2, 0, 1.2) for dz in (-1.2, 0, 1.2)])
    samples = candidates[:, None, :] + ring[None]
    ground_near = field.height(samples[..., 0], samples[..., 1])
    flattest = candidates[np.argmin(ground_near.max(axis=1) - ground_near.min(axis=1))]
    mesh_xz = tuple(flattest)
    # The sphere: in the lowest spot 3.5 to 5 units away from the mesh.
    apart = np.linalg.norm(candidates - flattest, axis=1)
    ring_ok = (apart >= 3.5) & (apart <= 5.0)
    lowest = np.argmin(np.where(ring_ok, ground_near.mean(axis=1), np.inf))
    sphere_xz = tuple(candidates[lowest])
    ball = geom.Sphere((sphere_xz[0], ground(*sphere_xz) + 0.8, sphere_xz[1]), 1.1)
    loaded = geom.TriangleMesh.load(mesh_path)
    vertices = np.asarray(loaded.vertices, dtype=float)
    faces = np.asarray(loaded.faces)
    lower, upper = vertices.min(axis=0), vertices.max(axis=0)
    scale = 2.8 / float((upper - lower).max())
    centre = (lower + upper) / 2
    placed = (vertices - centre) * scale
    placed[:, 1] -= placed[:, 1].min()
    under = field.height(placed[:, 0] + mesh_xz[0], placed[:, 2] + mesh_xz[1])
    placed += [mesh_xz[0], float(np.nanmin(under)) - 0.1, mesh_xz[1]]  # sits on the ground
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
                             rng.uniform(high + 0.5, high + 6.0, count),
                             rng.uniform(0.3, size - 0.3, count)])
        return x, rng.normal(scale=0.3, size=(count, 3))

    x, v = spawn(n)
    state = State(x, v)
    system = SecondOrder([Gravity((0.0, -9.81, 0.0)), Drag(0.02)])

    # Scene, ray cast once per picture size with the shapes' own intersect_segments.
    camera = _camera(azimuth=-58.0, elevation=30.0)
    right, up, forward = camera
    earth = colormaps["gist_earth"]

    def terrain_colour(points):
        return earth(0.3 + 0.55 * (points[:, 1] - low) / max(high - low, 1e-12))[:, :3]

    def flat(rgb):
        return lambda points: np.tile(rgb, (points.shape[0], 1))

    paints = [terrain_colour, flat([0.62, 0.72, 0.88]), flat([0.95, 0.55, 0.33])]
    light = np.array([-0.45, 0.8, -0.4])
    light /= np.linalg.norm(light)
    top = high + 6.0
    corners = np.array([[x_, y_, z_] for x_ in (0, size) for y_ in (low, top)
                        for z_ in (0, size)], dtype=float)
    sx, sy, depth = corners @ right, corners @ up, corners @ forward
    pad = 0.03 * (sx.max() - sx.min())
    limits = ((sx.min() - pad, sx.max() + pad), (sy.min() - pad, sy.max() + pad))
    depth_range = (depth.min() - 1.0, depth.max() + 1.0)
    aspect = (limits[1][1] - limits[1][0]) / (limits[0][1] - limits[0][0])
    gif_width, png_width = (240, 480) if quick else (480, 960)
    gif_size = (gif_width, int(round(gif_width * aspect)))
    png_size = (png_width, int(round(png_width * aspect)))
    # The heightfield's walls reach down without end: draw them cut off by a box (whose
    # hits count where they lie below the surface) so the terrain looks like a block.
    walls = geom.Box((size / 2, (low - 0.6 + high) / 2, size / 2),
                     (size / 2, (high - low + 0.6) / 2, size / 2))

    def below_ground(points):
        inside = np.clip(points[:, [0, 2]], 0.0, size)
        return points[:, 1] < field.height(inside[:, 0], inside[:, 1])

    # Rendering uses the same triangles as an open TriangleMesh (one ray per pixel).
    surface = _surface_mesh(field)
    scene = [surface, *shapes[1:], walls]
    paints.append(flat([0.36, 0.27, 0.2]))
    backgrounds = {s: _ray_cast(scene, paints, camera, limits, depth_range, s, light,
                                accept=[None, None, None, below_ground])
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
        shown = _visible(p, scene[:-1], forward, reach) & (p[:, 1] > low - 0.5)
        depth = p[shown] @ forward
        order = np.argsort(-depth)
        q = p[shown][order]
        tint = rain(np.clip((q[:, 1] - low) / (top - low), 0, 1) * 0.8 + 0.15)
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
    # One palette for every frame (from a mosaic of the first and last frames), undithered,
    # so colours do not flicker between frames and the GIF stays small.
    mosaic = Image.new("RGB", (pictures[0].width, 2 * pictures[0].height))
    mosaic.paste(pictures[0], (0, 0))
    mosaic.paste(pictures[-1], (0, pictures[0].height))
    palette = mosaic.quantize(colors=255, method=Image.Quantize.MEDIANCUT)
    frames_p = [p.quantize(palette=palette, dither=Image.Dither.NONE)
                for p in pictures]
    frames_p[0].save(gif, save_all=True, append_images=frames_p[1:], duration=60, loop=0,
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


# ---- mixer ------------------------------------------------------------------------------


def _box_mesh(half, reverse=False):
    """Vertices ``(8, 3)`` and outward faces ``(12, 3)`` of the box ``[-half, half]``."""
    corners = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)], float)
    faces = np.array([[0, 1, 3], [0, 3, 2], [4, 6, 7], [4, 7, 5], [0, 4, 5], [0, 5, 1],
                      [2, 3, 7], [2, 7, 6], [0, 2, 6], [0, 6, 4], [1, 5, 7], [1, 7, 3]])
    return corners * np.asarray(half, float), faces[:, ::-1] if reverse else faces


def _container_mesh(inner, wall):
    """A closed hollow box: the outer surface and the cavity's (facing inwards)."""
    v_out, f_out = _box_mesh(np.asarray(inner) + wall)
    v_in, f_in = _box_mesh(inner, reverse=True)
    return geom.TriangleMesh(np.vstack([v_out, v_in]), np.vstack([f_out, f_in + 8]))


def mixer(out, quick=False, quiet=False):
    """Particles stirred by a rotating paddle and a piston; writes ``mixer.gif`` and ``mixer.png``.

    The container is a closed hollow box mesh (static); the paddle is a box mesh
    rotating about the vertical axis (a rigid ``motion``), the piston an analytic
    ``geom.Box`` sliding back and forth along x (a moving posed box). Every frame
    prints the number of particles found inside any collider at that time
    (``contains``), which must be 0: a ``RuntimeError`` is raised otherwise.
    """
    plt = _pyplot()
    from PIL import Image

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    inner = np.array([1.5, 1.0, 1.0])
    container = _container_mesh(inner, 0.15)
    paddle_vertices, paddle_faces = _box_mesh([0.8, 0.5, 0.06])
    axis = np.array([0.5, 0.0, 0.0])  # the paddle turns about the vertical line through it
    # it reaches into the floor's wall, so that it sweeps the particles resting there
    paddle_vertices = paddle_vertices + [0.5, -0.55, 0.0]
    paddle = geom.TriangleMesh(paddle_vertices, paddle_faces)
    # the piston reaches into the walls: no particle passes it
    piston_half = np.array([0.15, 1.05, 1.05])
    piston = geom.Box((0.0, 0.0, 0.0), piston_half)
    piston_vertices = _box_mesh(piston_half)[0]  # for the drawing
    omega, stroke, frequency = 2.5, 0.25, 1.2

    def paddle_motion(t):
        c, s = np.cos(omega * t), np.sin(omega * t)
        rotation = np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])
        return rotation, axis - rotation @ axis

    def piston_x(t):
        return -1.0 + stroke * np.sin(frequency * t)  # the right face within [-1.1, -0.6]

    def piston_motion(t):
        return np.eye(3), np.array([piston_x(t), 0.0, 0.0])

    colliders = [Collider(container, restitution=0.3, friction=0.2),
                 Collider(paddle, restitution=0.4, friction=0.3, motion=paddle_motion),
                 Collider(piston, restitution=0.2, friction=0.1, motion=piston_motion)]
    n = 300 if quick else 2000
    frames = 5 if quick else 60
    substeps = 2 if quick else 4
    dt = 0.02
    rng = np.random.default_rng(SEED)
    x = rng.uniform([-0.7, -0.2, -0.95], [1.45, 0.95, 0.95], size=(n, 3))
    def bodies(t):
        """The paddle's and the piston's corners at ``t``, and the solids (independent of
        the colliders: a mesh of the moved vertices, the box posed)."""
        rotation, translation = paddle_motion(t)
        vertices = paddle_vertices @ rotation.T + translation
        return [(vertices, geom.TriangleMesh(vertices, paddle_faces)),
                (piston_vertices + piston_motion(t)[1], piston.posed(*piston_motion(t)))]

    keep = ~container.contains(x)
    for _, solid in bodies(0.0):
        keep &= ~solid.contains(x)
    state = State(x[keep])
    system = SecondOrder([Gravity((0.0, -9.81, 0.0)), Drag(0.05)])
    size = (4.0, 3.0) if quick else (6.4, 4.8)
    pictures = []

    def inside_count(state):
        found = container.contains(state.x)
        for _, solid in bodies(state.t):
            found |= solid.contains(state.x)
        return int(found.sum())

    def draw(state):
        fig, ax = plt.subplots(figsize=size, layout="constrained")
        fig.patch.set_facecolor("#0d1117")
        ax.set_facecolor("#0d1117")
        # top view (x, z), particles coloured by speed
        speed = np.sqrt(np.sum(state.v * state.v, axis=1))
        ax.scatter(state.x[:, 0], state.x[:, 2], s=7, c=speed, cmap="plasma", vmin=0.0,
                   vmax=2.0, linewidths=0, zorder=2)
        for (vertices, _), colour in zip(bodies(state.t), ("#ff7f0e", "#e8e3d3"), strict=True):
            from scipy.spatial import ConvexHull

            hull = ConvexHull(vertices[:, [0, 2]])
            outline = vertices[hull.vertices][:, [0, 2]]
            ax.fill(outline[:, 0], outline[:, 1], color=colour, alpha=0.55, zorder=3)
        ax.plot([-inner[0], inner[0], inner[0], -inner[0], -inner[0]],
                [-inner[2], -inner[2], inner[2], inner[2], -inner[2]], color="#8b949e")
        ax.set_xlim(-1.7, 1.7)
        ax.set_ylim(-1.2, 1.2)
        ax.set_aspect("equal")
        ax.set_axis_off()
        ax.set_title(f"mixer (top view, colour: speed): rotating paddle and piston "
                     f"(moving mesh and box), t = {state.t:.2f}",
                     color="white", fontsize=9)
        fig.canvas.draw()
        picture = Image.fromarray(np.asarray(fig.canvas.buffer_rgba())).convert("RGB")
        plt.close(fig)
        return picture

    with _progress(frames * substeps, "mixer", quiet) as bar:
        for frame in range(frames):
            for _ in range(substeps):
                state = step(system, state, dt, colliders=colliders)
                bar.update(1)
            count = inside_count(state)
            if not quiet:
                print(f"mixer frame {frame}: t = {state.t:.2f}, particles inside a collider: "
                      f"{count}")
            if count:
                raise RuntimeError(f"mixer frame {frame}: {count} particles inside a collider")
            pictures.append(draw(state))
    gif = out / "mixer.gif"
    pictures[0].save(gif, save_all=True, append_images=pictures[1:], duration=80, loop=0)
    png = out / "mixer.png"
    draw(state).save(png)
    return [gif, png]


DEMOS = {"stability": stability, "terrain": terrain, "stream": stream, "mixer": mixer}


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
