"""Occupancy grids in ROS map_server's files: a trinary PGM image and its YAML description."""

import dataclasses as dc
import math
import re
from pathlib import Path

import numpy as np
import yaml

from youbot_drake.autonomy.mapping.occupancy_grid import GridSettings, OccupancyGrid

# ROS map_server's trinary pixel values, as map_saver writes them.
PGM_OCCUPIED, PGM_FREE, PGM_UNKNOWN = 0, 254, 205


def to_ros_map(grid, path_stem) -> tuple[Path, Path]:
    """Writes `grid` (an OccupancyGrid) as path_stem.pgm and path_stem.yaml (map_server's
    trinary format); returns both paths.

    Occupied 0, free 254, unknown 205; the image's top row is the grid's highest y; origin is
    the lower-left corner of the lower-left cell, yaw 0.
    """
    stem = Path(path_stem)
    stem.parent.mkdir(parents=True, exist_ok=True)
    pgm, yml = stem.with_name(stem.name + ".pgm"), stem.with_name(stem.name + ".yaml")
    image = np.full(grid.shape, PGM_UNKNOWN, dtype=np.uint8)
    image[grid.free()] = PGM_FREE
    image[grid.occupied()] = PGM_OCCUPIED
    n_rows, n_cols = grid.shape
    header = f"P5\n# youbot-drake occupancy grid\n{n_cols} {n_rows}\n255\n".encode()
    pgm.write_bytes(header + np.flipud(image).tobytes())
    yml.write_text(
        f"image: {pgm.name}\n"
        f"resolution: {grid.settings.resolution_m!r}\n"
        f"origin: [{grid.lower_left_xy[0]!r}, {grid.lower_left_xy[1]!r}, 0.0]\n"
        "negate: 0\n"
        "occupied_thresh: 0.65\n"
        "free_thresh: 0.196\n"
        "mode: trinary\n"
    )
    return pgm, yml


def from_ros_map(path_stem, settings: GridSettings | None = None) -> OccupancyGrid:
    """Reads path_stem.yaml and its image (a square trinary map with yaw 0).

    The grid takes the file's resolution and size and the rest of settings (defaults if
    None); occupied cells get max_logodds, free cells min_logodds, unknown ones the middle of
    the unknown band. A missing or malformed file raises ValueError naming the file.
    """
    stem = Path(path_stem)
    yml = stem.with_name(stem.name + ".yaml")
    meta = _read_map_yaml(yml)
    image_path = Path(meta["image"])
    if not image_path.is_absolute():
        image_path = yml.parent / image_path
    pixels = _read_pgm(image_path)
    n_rows, n_cols = pixels.shape
    if n_rows != n_cols:
        raise ValueError(f"{image_path}: expected a square map, got {n_cols} x {n_rows} pixels")
    occupancy = (255.0 - pixels) / 255.0
    if meta["negate"]:
        occupancy = 1.0 - occupancy
    res = meta["resolution"]
    base = settings or GridSettings()
    grid_settings = dc.replace(base, resolution_m=res, size_m=n_cols * res)
    origin = meta["origin"]
    grid = OccupancyGrid(grid_settings, (origin[0] + n_cols * res / 2, origin[1] + n_rows * res / 2))
    s = grid.settings
    values = np.full(pixels.shape, (s.free_below_logodds + s.occupied_above_logodds) / 2, np.float32)
    values[occupancy > meta["occupied_thresh"]] = s.max_logodds
    values[occupancy < meta["free_thresh"]] = s.min_logodds
    grid.logodds[:] = np.flipud(values)
    return grid


def _read_map_yaml(path: Path) -> dict:
    try:
        text = path.read_text()
    except FileNotFoundError:
        raise ValueError(f"{path}: no such map file") from None
    except (OSError, UnicodeDecodeError) as e:
        raise ValueError(f"{path}: cannot read the map file ({e})") from None
    try:
        meta = yaml.safe_load(text)
    except yaml.YAMLError as e:  # its text spans lines: the place and the problem in one
        mark = getattr(e, "problem_mark", None)
        where = f" at line {mark.line + 1}, column {mark.column + 1}" if mark else ""
        raise ValueError(f"{path}: not valid YAML{where}: {getattr(e, 'problem', None) or 'cannot be parsed'}") from None
    if not isinstance(meta, dict):
        raise ValueError(f"{path}: expected a mapping with keys image, resolution and origin, got {meta!r}")
    missing = [k for k in ("image", "resolution", "origin") if k not in meta]
    if missing:
        raise ValueError(f"{path}: missing key(s) {', '.join(missing)}")
    out = {"image": meta["image"]}
    if not isinstance(meta["image"], str) or not meta["image"]:
        raise ValueError(f"{path}: image: expected the image's file name, got {meta['image']!r}")
    out["resolution"] = _number(path, meta, "resolution", lambda v: v > 0, "a positive cell size in m")
    origin = meta["origin"]
    if not (isinstance(origin, list) and len(origin) == 3
            and all(isinstance(v, (int, float)) and math.isfinite(v) for v in origin)):
        raise ValueError(f"{path}: origin: expected [x, y, yaw] (three numbers), got {origin!r}")
    if origin[2] != 0:
        raise ValueError(f"{path}: origin: expected yaw 0 (rotated maps are not supported), got {origin[2]!r}")
    out["origin"] = [float(v) for v in origin]
    out["negate"] = meta.get("negate", 0)
    if out["negate"] not in (0, 1):
        raise ValueError(f"{path}: negate: expected 0 or 1, got {out['negate']!r}")
    out["occupied_thresh"] = _number(path, meta, "occupied_thresh", lambda v: 0 <= v <= 1,
                                     "a probability in [0, 1]", 0.65)
    out["free_thresh"] = _number(path, meta, "free_thresh", lambda v: 0 <= v <= out["occupied_thresh"],
                                 "a probability in [0, occupied_thresh]", 0.196)
    mode = meta.get("mode", "trinary")
    if mode != "trinary":
        raise ValueError(f"{path}: mode: expected 'trinary' (the only mode read), got {mode!r}")
    return out


def _number(path: Path, meta: dict, key: str, ok, expected: str, default=None) -> float:
    value = meta.get(key, default)
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value) or not ok(value):
        raise ValueError(f"{path}: {key}: expected {expected}, got {value!r}")
    return float(value)


# Binary PGM: "P5", width, height, maxval, separated by whitespace or comments, then one
# whitespace byte and the pixels, row by row from the top.
_SEP = rb"(?:\s|#[^\n]*\n)+"
_PGM_HEADER = re.compile(rb"P5" + _SEP + rb"(\d+)" + _SEP + rb"(\d+)" + _SEP + rb"(\d+)\s")


def _read_pgm(path: Path) -> np.ndarray:
    try:
        data = path.read_bytes()
    except FileNotFoundError:
        raise ValueError(f"{path}: no such map image") from None
    except OSError as e:
        raise ValueError(f"{path}: cannot read the map image ({e})") from None
    if not data.startswith(b"P5"):
        raise ValueError(f"{path}: not a binary PGM image (expected it to start with 'P5')")
    header = _PGM_HEADER.match(data)
    if header is None:
        raise ValueError(f"{path}: unreadable PGM header (expected 'P5 width height maxval')")
    width, height, maxval = (int(g) for g in header.groups())
    if width < 1 or height < 1:
        raise ValueError(f"{path}: expected a positive image size, got {width} x {height}")
    if not 1 <= maxval <= 255:
        raise ValueError(f"{path}: expected 8-bit pixels (maxval 1..255), got maxval {maxval}")
    body = data[header.end():]
    if len(body) < width * height:
        raise ValueError(f"{path}: truncated: expected {width * height} bytes of pixels, found {len(body)}")
    pixels = np.frombuffer(body, dtype=np.uint8, count=width * height).reshape(height, width)
    return pixels.astype(float) * (255.0 / maxval)
