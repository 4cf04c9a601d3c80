"""Exact ray casts against the scene's boxes, cylinders and spheres, in numpy.

`cast_rays` is the plain core: rays from one origin against shapes posed in the world, each
ray's distance to the first surface it meets (inf for none). `SceneShapes` gathers the shapes a
sensor sees (every geometry with the perception role, as a renderer would draw them, except the
bodies it is told to leave out) and poses them from a SceneGraph query at each cast: a frame's
pose comes from the query, a geometry's pose in its frame is fixed.

A ray that starts inside a shape does not see that shape (a renderer culls the faces it sees
from behind).
"""

from __future__ import annotations

import dataclasses as dc

import numpy as np
from pydrake.geometry import Box, Cylinder, Role, Sphere


@dc.dataclass
class PosedShapes:
    """Shapes of one kind in the world: rotations R_WG (n, 3, 3), origins p_WG (n, 3), and
    their sizes: box half sizes (n, 3); cylinder (radius, half length) (n, 2); sphere radius (n, 1)."""

    rotations: np.ndarray
    origins: np.ndarray
    sizes: np.ndarray
    # What _near works out from the shapes alone, kept for the next cast of the same shapes
    # (a scene at rest is posed once: SceneShapes.posed): the bounding radii, and the half
    # extents along the last plane normal asked for.
    _radius: np.ndarray | None = dc.field(default=None, repr=False, compare=False)
    _extent: tuple | None = dc.field(default=None, repr=False, compare=False)


def _in_frames(shapes: PosedShapes, origin, directions):
    """The rays in each shape's frame: origins (n, 3), directions (n, m, 3)."""
    o = np.matmul((origin[None] - shapes.origins)[:, None, :], shapes.rotations)[:, 0, :]
    d = np.matmul(directions[None], shapes.rotations)
    return o, d


def _first_positive(*candidates):
    """The smallest of each element's candidates that is > 0 (inf if none)."""
    out = np.full(candidates[0].shape, np.inf)
    for t in candidates:
        out = np.where((t > 0) & (t < out), t, out)
    return out


def _boxes(shapes: PosedShapes, origin, directions):
    o, d = _in_frames(shapes, origin, directions)
    near, far = -np.inf, np.inf
    inside = True  # within the slabs that every ray runs parallel to
    for k in range(3):  # the slabs, one axis at a time (numpy reduces a last axis of 3 slowly)
        dk = d[..., k]
        h, ok = shapes.sizes[:, k, None], o[:, k, None]
        if not dk.any():
            # Every ray parallel to this slab (a level scan and upright boxes: the z axis):
            # inside it for every t or for none.
            inside = inside & (np.abs(ok) < h)
            continue
        # A ray parallel to a slab is inside it for every t or for none; a tiny component
        # gives the same answer within any range.
        inv = 1.0 / np.where(dk == 0.0, 1e-300, dk)
        t1, t2 = (-h - ok) * inv, (h - ok) * inv
        near, far = np.maximum(near, np.minimum(t1, t2)), np.minimum(far, np.maximum(t1, t2))
    return np.where((near <= far) & (near > 0) & inside, near, np.inf).min(axis=0)


def _cylinders(shapes: PosedShapes, origin, directions):
    o, d = _in_frames(shapes, origin, directions)
    radius, half = shapes.sizes[:, 0, None], shapes.sizes[:, 1, None]
    ox, oy, oz = (o[:, None, k] for k in range(3))
    dx, dy, dz = d[..., 0], d[..., 1], d[..., 2]
    # The side: |(o + t d)_xy| = r, within the length.
    a = dx * dx + dy * dy
    b = ox * dx + oy * dy
    c = ox * ox + oy * oy - radius * radius
    disc = b * b - a * c
    with np.errstate(divide="ignore", invalid="ignore"):
        t_side = np.where((disc >= 0) & (a > 0), (-b - np.sqrt(np.maximum(disc, 0.0))) / a, np.inf)
        t_side = np.where(np.abs(oz + t_side * dz) <= half, t_side, np.inf)
        # The caps: z = +/- half, within the radius; no ray meets them when every ray runs
        # parallel to them (a level scan and upright cylinders: the tables).
        caps = []
        for z in ((-half, half) if dz.any() else ()):
            t = np.where(dz != 0, (z - oz) / dz, np.inf)
            x, y = ox + t * dx, oy + t * dy
            caps.append(np.where(x * x + y * y <= radius * radius, t, np.inf))
    # From inside (c < 0 and within the length) nothing is seen, as for a box.
    outside = ~((c < 0) & (np.abs(oz) <= half))
    return np.where(outside, _first_positive(t_side, *caps), np.inf).min(axis=0)


def _spheres(shapes: PosedShapes, origin, directions):
    oc = origin[None] - shapes.origins
    b = np.einsum("mj,nj->nm", directions, oc)
    c = np.sum(oc * oc, axis=1)[:, None] - shapes.sizes[:, :1] ** 2
    disc = b * b - c
    t = -b - np.sqrt(np.maximum(disc, 0.0))
    return np.where((disc >= 0) & (c > 0) & (t > 0), t, np.inf).min(axis=0)


_CAST = {"box": _boxes, "cylinder": _cylinders, "sphere": _spheres}
_SIZES = {"box": 3, "cylinder": 2, "sphere": 1}  # numbers in a shape's size


def _near(kind: str, shapes: PosedShapes, origin, normal, max_range: float) -> np.ndarray:
    """Which shapes a ray from `origin` in the plane through it with `normal` (None: any ray)
    may meet within max_range: the others are left out of the cast (an exact test on the
    plane, a bounding sphere for the range)."""
    if shapes._radius is None:
        if kind == "box":
            shapes._radius = np.sqrt(np.sum(shapes.sizes**2, axis=1))
        elif kind == "cylinder":
            shapes._radius = np.hypot(shapes.sizes[:, 0], shapes.sizes[:, 1])
        else:
            shapes._radius = shapes.sizes[:, 0]
    radius = shapes._radius
    offset = shapes.origins - origin
    keep = np.sqrt(np.sum(offset**2, axis=1)) <= max_range + radius
    if normal is not None:
        normal = np.asarray(normal, dtype=float)
        if shapes._extent is None or not np.array_equal(shapes._extent[0], normal):
            # The shape's half extent along the normal (its support function).
            if kind == "box":
                extent = np.sum(np.abs(np.einsum("nji,j->ni", shapes.rotations, normal)) * shapes.sizes, axis=1)
            elif kind == "cylinder":
                along = np.abs(shapes.rotations[:, :, 2] @ normal)
                extent = along * shapes.sizes[:, 1] + np.sqrt(np.maximum(0.0, 1 - along**2)) * shapes.sizes[:, 0]
            else:
                extent = radius
            shapes._extent = (normal.copy(), extent)
        keep &= np.abs(offset @ normal) <= shapes._extent[1]
    return keep


def cast_rays(origin, directions, shapes: dict[str, PosedShapes], plane_normal=None,
              max_range: float = np.inf) -> np.ndarray:
    """Distances (m) along each unit direction (m, 3) from `origin` (3,) in the world to the
    first surface of any of `shapes` ({"box" | "cylinder" | "sphere": PosedShapes}); inf where
    a ray meets none. With the unit `plane_normal` of a plane holding every ray, and a
    `max_range`, shapes the rays cannot reach are skipped; a distance beyond max_range may
    come back as it is or as inf."""
    origin = np.asarray(origin, dtype=float)
    directions = np.asarray(directions, dtype=float)
    best = np.full(len(directions), np.inf)
    for kind, posed in shapes.items():
        if not len(posed.sizes):
            continue
        keep = _near(kind, posed, origin, plane_normal, max_range)
        if keep.any():
            near = PosedShapes(posed.rotations[keep], posed.origins[keep], posed.sizes[keep])
            best = np.minimum(best, _CAST[kind](near, origin, directions))
    return best


def _kind_and_size(shape) -> tuple[str, list[float]]:
    if isinstance(shape, Box):
        return "box", [shape.width() / 2, shape.depth() / 2, shape.height() / 2]
    if isinstance(shape, Cylinder):
        return "cylinder", [shape.radius(), shape.length() / 2]
    if isinstance(shape, Sphere):
        return "sphere", [shape.radius()]
    raise ValueError(f"the ray cast knows boxes, cylinders and spheres, not {type(shape).__name__}")


class SceneShapes:
    """The perceived geometry of a scene graph, less the bodies whose frames are in
    `hidden_frames`, for `cast_rays`. Build after every geometry is registered (after
    plant.Finalize()); geometry added later is not seen."""

    def __init__(self, inspector, hidden_frames=()):
        hidden = set(hidden_frames)
        rows: dict[str, list] = {kind: [] for kind in _CAST}
        for geometry in inspector.GetAllGeometryIds(Role.kPerception):
            frame = inspector.GetFrameId(geometry)
            if frame in hidden:
                continue
            kind, size = _kind_and_size(inspector.GetShape(geometry))
            rows[kind].append((frame, inspector.GetPoseInFrame(geometry), size))
        # The frames whose poses a cast reads, and for each kind: which frame each shape is on,
        # its fixed pose in that frame, its size.
        self._frames = sorted({frame for kind in rows.values() for frame, _, _ in kind}, key=lambda f: f.get_value())
        index = {frame: i for i, frame in enumerate(self._frames)}
        self._shapes = {}
        for kind, items in rows.items():
            self._shapes[kind] = (
                np.array([index[f] for f, _, _ in items], dtype=int),
                np.array([X.rotation().matrix() for _, X, _ in items]).reshape(-1, 3, 3),
                np.array([X.translation() for _, X, _ in items]).reshape(-1, 3),
                np.array([s for _, _, s in items], dtype=float).reshape(len(items), _SIZES[kind]),
            )
        # The frames' poses at the last call of posed, and what it returned.
        self._last = (None, None)

    def count(self) -> dict[str, int]:
        """How many shapes of each kind the casts see."""
        return {kind: len(frames) for kind, (frames, *_) in self._shapes.items()}

    def posed(self, query_object) -> dict[str, PosedShapes]:
        """Every shape at its pose in the world now. A kind of shape none of whose frames has
        moved since the last call is the last call's PosedShapes (the same numbers: the same
        arithmetic on the same poses), so a scene at rest is posed once."""
        X_WF = np.array([query_object.GetPoseInWorld(frame).GetAsMatrix34() for frame in self._frames]).reshape(-1, 3, 4)
        R_WF, p_WF = X_WF[:, :, :3], X_WF[:, :, 3]
        last_X, last = self._last
        out = {}
        for kind, (frame, R_FG, p_FG, sizes) in self._shapes.items():
            if last_X is not None and np.array_equal(X_WF[frame], last_X[frame]):
                out[kind] = last[kind]
                continue
            R, p = R_WF[frame], p_WF[frame]
            out[kind] = PosedShapes(R @ R_FG, p + np.einsum("nij,nj->ni", R, p_FG), sizes)
        self._last = (X_WF, out)
        return out

    def cast(self, query_object, origin, directions, plane_normal=None, max_range: float = np.inf) -> np.ndarray:
        """cast_rays against the scene as `query_object` (a SceneGraph query) has it now."""
        return cast_rays(origin, directions, self.posed(query_object), plane_normal, max_range)
