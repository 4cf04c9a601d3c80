"""Speed of the object perception on clouds like the ones the mission gathers round tables 1 and 2.

    python -m benchmarks.perception_speed [--repeats 30] [--spacing-mm 6] [--out out/bench]

The clouds: points spread over the visible surfaces (sides and top) of house_2022's five
table-1 objects, and of table 2's five packed ones (lying, tilted, touching), taken from the
scenario (the benchmark may read it; the perception sees only the points), every `spacing-mm`
with 1 mm of noise, plus the table top's points around them and a few points below it; each
object's points carry its colour, shaded by a random factor in [0.4, 1] a point. The narrow
camera shots of the mission put 4-8 mm between points at 0.6-1.2 m. Measured, as medians over
repeats: points_on_table, cluster_objects (DBSCAN, the objects' estimates) and classify_table
on table 1, and segment_objects (colour and contact segments, full-pose fits) on both tables.
The mission runs them inside a control tick, whose budget is 50 ms; segment_objects runs once
a table model (a few times a mission), and is given no target.
"""

import argparse
import math
import statistics
import time

import numpy as np
from scipy.spatial.transform import Rotation

from youbot_drake.autonomy.perception.objects import classify_table, cluster_objects, points_on_table
from youbot_drake.autonomy.perception.segmentation import segment_objects
from youbot_drake.autonomy.perception.tables import TABLE_HEIGHT_M
from youbot_drake.station.scenario import load_scenario

from benchmarks.report import write_report

TARGETS_MS = {"cluster_objects_ms": 50.0}
NOISE_M = 0.001


def surface_points(obj, spacing_m: float, rng) -> np.ndarray:
    """Points on an object's sides and top (not its bottom, which stands on the table)."""
    sx, sy, sz = obj.size_m
    if obj.shape == "box":
        faces = []
        for axis, (a, b) in ((0, (sy, sz)), (1, (sx, sz))):
            u, v = np.meshgrid(np.arange(-a / 2, a / 2, spacing_m), np.arange(-b / 2, b / 2, spacing_m))
            for sign in (-1, 1):
                face = np.zeros((u.size, 3))
                face[:, axis] = sign * (sx, sy)[axis] / 2
                face[:, 1 - axis], face[:, 2] = u.ravel(), v.ravel()
                faces.append(face)
        u, v = np.meshgrid(np.arange(-sx / 2, sx / 2, spacing_m), np.arange(-sy / 2, sy / 2, spacing_m))
        faces.append(np.column_stack([u.ravel(), v.ravel(), np.full(u.size, sz / 2)]))
        local = np.vstack(faces)
    else:
        radius = sx / 2
        angles = np.arange(0.0, 2 * math.pi, spacing_m / radius)
        a, z = np.meshgrid(angles, np.arange(-sz / 2, sz / 2, spacing_m))
        side = np.column_stack([radius * np.cos(a.ravel()), radius * np.sin(a.ravel()), z.ravel()])
        u, v = np.meshgrid(np.arange(-radius, radius, spacing_m), np.arange(-radius, radius, spacing_m))
        inside = np.hypot(u, v) <= radius
        top = np.column_stack([u[inside], v[inside], np.full(inside.sum(), sz / 2)])
        local = np.vstack([side, top])
    rotation = Rotation.from_euler("xyz", obj.rpy_deg, degrees=True).as_matrix()
    return local @ rotation.T + obj.xyz_m + rng.normal(0.0, NOISE_M, local.shape)


def table_cloud(table_name: str, spacing_m: float, seed: int = 0):
    """(points (N, 3), colours (N, 3), table centre) of one table's objects and top (see the module)."""
    scenario = load_scenario("house_2022")
    (table,) = (t for t in scenario.house.tables if t.name == table_name)
    center = np.array(table.center_xy)
    rng = np.random.default_rng(seed)
    objects, colors = [], []
    for o in scenario.house.objects:
        if o.table == table_name:
            points = surface_points(o, spacing_m, rng)
            objects.append(points)
            colors.append(np.asarray(o.color_rgba[:3]) * rng.uniform(0.4, 1.0, (len(points), 1)))
    # The table's top round them, and the floor and the rim's side below it (left out by points_on_table).
    r = np.sqrt(rng.uniform(0, 0.38 ** 2, 2000))
    t = rng.uniform(0, 2 * math.pi, 2000)
    top = np.column_stack([center[0] + r * np.cos(t), center[1] + r * np.sin(t), np.full(2000, TABLE_HEIGHT_M)])
    below = np.column_stack([center + rng.uniform(-0.6, 0.6, (500, 2)), rng.uniform(0.0, 0.18, 500)])
    brown = np.tile([0.45, 0.28, 0.15], (2500, 1))
    points = np.vstack([*objects, top + rng.normal(0, NOISE_M, top.shape), below])
    return points, np.vstack([*colors, brown]), center


def median_ms(function, repeats: int) -> float:
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        function()
        times.append(time.perf_counter() - start)
    return 1e3 * statistics.median(times)


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=30)
    parser.add_argument("--spacing-mm", type=float, default=6.0)
    parser.add_argument("--out", default="out/bench")
    args = parser.parse_args(argv)
    cloud, colors, center = table_cloud("Table1", args.spacing_mm / 1000)
    on_table = points_on_table(cloud, center)
    estimates = cluster_objects(on_table)  # a warm-up, and the check that it sees five objects
    figures = {
        "cloud_points": len(cloud),
        "points_on_table": len(on_table),
        "objects_found": len(estimates),
        "points_on_table_ms": median_ms(lambda: points_on_table(cloud, center), args.repeats),
        "cluster_objects_ms": median_ms(lambda: cluster_objects(on_table), args.repeats),
        "classify_table_ms": median_ms(lambda: classify_table(on_table, center), args.repeats),
    }
    # segment_objects takes the table's points and their colours (the rows of points_on_table's).
    for name, key in (("Table1", "table1"), ("Table2", "table2_packed")):
        cloud, colors, center = table_cloud(name, args.spacing_mm / 1000)
        near = np.hypot(*(cloud[:, :2] - center).T) <= 0.43
        points, point_colors = cloud[near], colors[near]
        figures[f"segment_{key}_points"] = int((points[:, 2] >= TABLE_HEIGHT_M + 0.01).sum())
        figures[f"segment_{key}_objects"] = len(segment_objects(points, point_colors))
        figures[f"segment_{key}_ms"] = median_ms(lambda: segment_objects(points, point_colors), max(3, args.repeats // 5))
    for name, value in figures.items():
        target = TARGETS_MS.get(name)
        print(f"{name:>20}: {value:.2f}" if isinstance(value, float) else f"{name:>20}: {value}",
              f"(target < {target} ms)" if target else "")
    write_report(args.out, "perception_speed", {"repeats": args.repeats, "spacing_mm": args.spacing_mm,
                                                **figures, "targets_ms": TARGETS_MS})


if __name__ == "__main__":
    main()
