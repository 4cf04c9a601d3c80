"""The colour of each depth point: the RGB-D camera's colour pixel on the point's ray.

The youBot's camera renders its depth and its colour image from one pose with one view angle
(the course's rgbdSensor), so the two images share their optical centre and axis and differ
only in their sizes: registering colour to depth is a projection of each depth point into the
colour image, with no extrinsic offset. The intrinsics are the camera's documented pinhole
(station/sensors/camera.py and rendering.py): square pixels, the focal length
(max(width, height) / 2) / tan(view angle / 2) px, the principal point at the image's middle,
and pixel (u, v) looking through its centre, ((u + 0.5 - width / 2) / f, (v + 0.5 - height / 2) / f)
in the camera's optical frame (x right, y down, z forward).

The points are the camera's own output, in its sensor frame S (x forward along the optical
axis, y left, z up). A point's colour is the colour pixel its ray passes through (a depth pixel's
ray passes through the corner of four colour pixels when the colour image is an even multiple
of the depth image; the one below and right of it is taken, half a colour pixel off).
"""

import math

import numpy as np


def focal_px(width_px: int, height_px: int, view_angle_rad: float) -> float:
    """The camera's focal length in pixels for an image size and a view angle (across the larger side)."""
    return (max(width_px, height_px) / 2) / math.tan(view_angle_rad / 2)


def point_colors(points_S, color_image, view_angle_rad: float) -> np.ndarray:
    """(N, 3) colours in [0, 1] of the camera's points (3 N flat, 3 x N or N x 3, sensor frame)
    from its colour image (h, w, 3 or 4, uint8, as captured with those points); NaN rows where
    a point is NaN, behind the camera, or outside the colour image."""
    p = np.asarray(points_S, dtype=float)
    if p.ndim == 1 or (p.ndim == 2 and p.shape[0] == 3 and p.shape[1] != 3):
        p = p.reshape(3, -1).T
    image = np.asarray(color_image)
    height, width = image.shape[:2]
    f = focal_px(width, height, view_angle_rad)
    colors = np.full((len(p), 3), np.nan)
    with np.errstate(invalid="ignore", divide="ignore"):
        ahead = np.isfinite(p).all(axis=1) & (p[:, 0] > 0)
        # Optical frame: x right = -y_S, y down = -z_S, z forward = x_S.
        # (+ a millionth of a pixel: a ray on a pixel corner takes the pixel below and right)
        u = np.floor(width / 2 + f * -p[:, 1] / p[:, 0] + 1e-6)
        v = np.floor(height / 2 + f * -p[:, 2] / p[:, 0] + 1e-6)
    inside = ahead & (u >= 0) & (u < width) & (v >= 0) & (v < height)
    colors[inside] = image[v[inside].astype(int), u[inside].astype(int), :3] / 255.0
    return colors
