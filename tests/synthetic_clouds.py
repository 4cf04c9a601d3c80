"""Synthetic depth clouds of scenario objects, with colours: a small pinhole camera ray-cast here
against boxes and cylinders at their scenario poses, the table tops and the floor. Each pixel
keeps its nearest hit (objects hide one another, only faces turned to the camera are seen),
plus 1 mm of noise; a pixel that sees nothing is a NaN row, as the robot's camera gives. Its
colour is the hit object's colour shaded by the cosine of the angle between the ray and the
surface (a headlight, as the camera's renderer has), the tables brown and the floor grey.
Only the tests read the scenario; the perception sees the points (and colours) alone.
"""

import math

import numpy as np
from scipy.spatial.transform import Rotation

from youbot_drake.autonomy.perception.tables import TABLE_HEIGHT_M

TABLE_RADIUS_M = 0.4
NOISE_M = 0.001
# The robot's camera: on the base, 0.226 m above the floor, looking level (youbot.sdf).
ROBOT_CAMERA_Z_M = 0.226


def pinhole_rays(eye, target, fov_deg, pixels):
    """Unit rays (pixels^2, 3) of a square pinhole camera at eye looking at target."""
    forward = np.subtract(target, eye) / np.linalg.norm(np.subtract(target, eye))
    right = np.cross(forward, [0.0, 0.0, 1.0])
    right /= np.linalg.norm(right)
    up = np.cross(right, forward)
    focal = (pixels / 2) / math.tan(math.radians(fov_deg) / 2)
    u = (np.arange(pixels) + 0.5 - pixels / 2) / focal
    uu, vv = np.meshgrid(u, u)
    rays = forward + uu.reshape(-1, 1) * right - vv.reshape(-1, 1) * up
    return rays / np.linalg.norm(rays, axis=1, keepdims=True)


def hit_box(eye, rays, center, rotation, size, normals=False):
    """Distance along each ray to an oriented box (slab test in its frame), inf if missed;
    with normals, also the hit face's |cos| to the ray."""
    o = (np.asarray(eye) - center) @ rotation
    d = rays @ rotation
    half = np.asarray(size) / 2
    with np.errstate(divide="ignore", invalid="ignore"):
        t1, t2 = (-half - o) / d, (half - o) / d
    entry = np.minimum(t1, t2)
    near = np.nanmax(entry, axis=1)
    far = np.nanmin(np.maximum(t1, t2), axis=1)
    t = np.where((far >= near) & (near > 0), near, np.inf)
    if not normals:
        return t
    axis = np.nanargmax(entry, axis=1)  # the slab entered last is the face hit
    return t, np.abs(d[np.arange(len(d)), axis])


def hit_cylinder(eye, rays, center, rotation, diameter, height, normals=False):
    """Distance along each ray to a capped cylinder (axis its frame's z), inf if missed; with
    normals, also the surface's |cos| to the ray."""
    o = (np.asarray(eye) - center) @ rotation
    d = rays @ rotation
    r, h = diameter / 2, height / 2
    a = d[:, 0] ** 2 + d[:, 1] ** 2
    b = 2 * (o[0] * d[:, 0] + o[1] * d[:, 1])
    c = o[0] ** 2 + o[1] ** 2 - r ** 2
    disc = b ** 2 - 4 * a * c
    with np.errstate(divide="ignore", invalid="ignore"):
        side = (-b - np.sqrt(disc)) / (2 * a)
        side_ok = (disc >= 0) & (side > 0) & (np.abs(o[2] + side * d[:, 2]) <= h)
        best = np.where(side_ok, side, np.inf)
        px, py = o[0] + side * d[:, 0], o[1] + side * d[:, 1]
        cosine = np.abs(px * d[:, 0] + py * d[:, 1]) / r
        for cap in (-h, h):
            t = (cap - o[2]) / d[:, 2]
            x, y = o[0] + t * d[:, 0], o[1] + t * d[:, 1]
            on_cap = (t > 0) & (x ** 2 + y ** 2 <= r ** 2) & (t < best)
            best = np.where(on_cap, t, best)
            cosine = np.where(on_cap, np.abs(d[:, 2]), cosine)
    return (best, np.nan_to_num(cosine)) if normals else best


TABLE_RGB = (0.45, 0.28, 0.15)
FLOOR_RGB = (0.6, 0.6, 0.6)


def depth_points(scene_objects, tables_xy, eye, target, fov_deg=60.0, pixels=160, rng=None, colors=False):
    """The world points (pixels^2, 3) one depth image gives: nearest hit of objects, table tops,
    floor; NaN rows where a ray meets nothing. With colors, also their colours (pixels^2, 3)."""
    rays = pinhole_rays(eye, target, fov_deg, pixels)
    eye = np.asarray(eye, float)
    nearest = np.full(len(rays), np.inf)
    rgb = np.full((len(rays), 3), np.nan)
    for obj in scene_objects:
        rotation = Rotation.from_euler("xyz", obj.rpy_deg, degrees=True).as_matrix()
        if obj.shape == "box":
            t, cosine = hit_box(eye, rays, np.asarray(obj.xyz_m), rotation, obj.size_m, normals=True)
        else:
            t, cosine = hit_cylinder(eye, rays, np.asarray(obj.xyz_m), rotation, obj.size_m[0], obj.size_m[2],
                                     normals=True)
        closer = t < nearest
        nearest = np.where(closer, t, nearest)
        shade = 0.3 + 0.7 * cosine[closer, None]
        rgb[closer] = shade * np.asarray(obj.color_rgba[:3])
    with np.errstate(divide="ignore", invalid="ignore"):
        for plane_z, discs, plane_rgb in ((TABLE_HEIGHT_M, tables_xy, TABLE_RGB), (0.0, None, FLOOR_RGB)):
            t = (plane_z - eye[2]) / rays[:, 2]
            xy = eye[:2] + t[:, None] * rays[:, :2]
            ok = t > 0
            if discs is not None:
                ok &= np.any([np.hypot(*(xy - c).T) <= TABLE_RADIUS_M for c in discs], axis=0)
            closer = ok & (t < nearest)
            nearest = np.where(closer, t, nearest)
            rgb[closer] = plane_rgb
    points = eye + nearest[:, None] * rays
    points[~np.isfinite(nearest)] = np.nan
    if rng is not None:
        points += rng.normal(0.0, NOISE_M, points.shape)
    return (points, rgb) if colors else points


def views_around(table_xy, distance_m, height_m, azimuths_deg, target_z=TABLE_HEIGHT_M + 0.05):
    """(eye, target) of cameras round a table, distance_m from its centre, looking at it."""
    out = []
    for a in np.radians(azimuths_deg):
        eye = (table_xy[0] + distance_m * math.cos(a), table_xy[1] + distance_m * math.sin(a), height_m)
        out.append((eye, (table_xy[0], table_xy[1], target_z)))
    return out


def cloud(scene_objects, table_xy, views, seed=0, **camera):
    rng = np.random.default_rng(seed)
    return np.concatenate([depth_points(scene_objects, [table_xy], eye, target, rng=rng, **camera)
                           for eye, target in views])


def colored_cloud(scene_objects, table_xy, views, seed=0, **camera):
    """(points (N, 3), colours (N, 3), camera positions (N, 3)) of several views merged."""
    rng = np.random.default_rng(seed)
    points, colors, eyes = [], [], []
    for eye, target in views:
        p, c = depth_points(scene_objects, [table_xy], eye, target, rng=rng, colors=True, **camera)
        points.append(p)
        colors.append(c)
        eyes.append(np.tile(np.asarray(eye, float), (len(p), 1)))
    return np.vstack(points), np.vstack(colors), np.vstack(eyes)


def true_height(obj):
    """The top of an object above the table top: its box's corners' highest z."""
    rotation = Rotation.from_euler("xyz", obj.rpy_deg, degrees=True).as_matrix()
    signs = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)])
    corners = signs * np.asarray(obj.size_m) / 2
    return obj.xyz_m[2] + (corners @ rotation.T)[:, 2].max() - TABLE_HEIGHT_M


