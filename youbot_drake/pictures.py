"""Pictures people would rather look at than read: the house plan of a scenario.

`draw_house(scenario, ax)` draws the ground truth (walls, tables, objects, beacons, the
robot's start) in world metres; maps and paths of later runs are drawn over it.
"""

import math

import matplotlib
import numpy as np

matplotlib.use("Agg")  # headless: pictures go to files
import matplotlib.pyplot as plt  # noqa: E402
from matplotlib import patches  # noqa: E402
from matplotlib.transforms import Affine2D  # noqa: E402

from youbot_drake import youbot_model as ym  # noqa: E402
from youbot_drake.station.scenario import Scenario  # noqa: E402

ROLE_COLOURS = {"easy": "#2b8a3e", "hard": "#c92a2a", "target": "#1864ab", "": "#7f5539"}


def draw_house(scenario: Scenario, ax) -> None:
    h = scenario.house
    half = h.size_m / 2
    ax.add_patch(patches.Rectangle((-half, -half), h.size_m, h.size_m, color="#f1ede4", zorder=0))
    for w in h.walls:
        rect = patches.Rectangle((-w.length_m / 2, -w.thickness_m / 2), w.length_m, w.thickness_m, color="#495057")
        rect.set_transform(Affine2D().rotate_deg(w.yaw_deg).translate(*w.center_xy) + ax.transData)
        ax.add_patch(rect)
    for t in h.tables:
        colour = ROLE_COLOURS.get(t.role, ROLE_COLOURS[""])
        ax.add_patch(patches.Circle(t.center_xy, t.diameter_m / 2, facecolor=colour, alpha=0.25, edgecolor=colour))
        ax.annotate(f"{t.name}\n{t.role}" if t.role else t.name, (t.center_xy[0], t.center_xy[1] + t.diameter_m / 2),
                    xytext=(0, 3), textcoords="offset points", ha="center", va="bottom", fontsize=6, color=colour)
    for o in h.objects:
        ax.plot(o.xyz_m[0], o.xyz_m[1], "s" if o.shape == "box" else "o", markersize=3,
                color=o.color_rgba[:3], markeredgecolor="k", markeredgewidth=0.3)
    for b in h.beacons:
        ax.plot(b.xyz_m[0], b.xyz_m[1], "^", color="#0c8599", markersize=7)
        ax.annotate(b.name, b.xyz_m[:2], xytext=(4, 4), textcoords="offset points", fontsize=7, color="#0c8599")
    draw_robot(ax, *scenario.robot_start.xy_m, math.radians(scenario.robot_start.yaw_deg), label="start")
    ax.set_xlim(-half - 0.3, half + 0.3)
    ax.set_ylim(-half - 0.3, half + 0.3)
    ax.set_aspect("equal")
    ax.set_xlabel("x (m, east)")
    ax.set_ylabel("y (m, north)")


def draw_robot(ax, x, y, yaw, label=None, colour="#e8590c"):
    body = patches.Rectangle((-ym.CHASSIS_HALF_LENGTH_M, -ym.CHASSIS_HALF_WIDTH_M), 2 * ym.CHASSIS_HALF_LENGTH_M,
                             2 * ym.CHASSIS_HALF_WIDTH_M, facecolor=colour, alpha=0.6)
    body.set_transform(Affine2D().rotate(yaw).translate(x, y) + ax.transData)
    ax.add_patch(body)
    ax.arrow(x, y, 0.45 * math.cos(yaw), 0.45 * math.sin(yaw), width=0.04, color=colour)
    if label:
        ax.annotate(label, (x, y), xytext=(6, -12), textcoords="offset points", fontsize=7, color=colour)


def save_house_plan(scenario: Scenario, path) -> None:
    fig, ax = plt.subplots(figsize=(6, 6), dpi=120)
    draw_house(scenario, ax)
    ax.set_title(f"{scenario.name}: the house (ground truth)")
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


def draw_grid(grid, ax, map_frame=None) -> None:
    """An occupancy grid as a picture: free white, occupied black, unknown grey; with
    map_frame (the grid's frame's pose in the world, x, y, yaw), placed through it."""
    image = np.full(grid.shape, 0.75)
    image[grid.free()] = 1.0
    image[grid.occupied()] = 0.0
    x0, y0 = grid.lower_left_xy
    size = grid.settings.size_m
    shown = ax.imshow(image, origin="lower", cmap="gray", vmin=0, vmax=1, extent=(x0, x0 + size, y0, y0 + size),
                      interpolation="nearest")
    if map_frame is not None:
        shown.set_transform(Affine2D().rotate(map_frame[2]).translate(map_frame[0], map_frame[1]) + ax.transData)


def save_map_picture(grid, scenario: Scenario, true_path, estimated_path, path, title: str = "",
                     map_frame=None) -> None:
    """The robot's map with the path it drove (true, and as it estimated it) and, faintly, the
    true walls: what the course drew to show a milestone. With map_frame (SLAM: the robot's
    start pose in the world) the map is drawn through it, the house in view."""
    fig, ax = plt.subplots(figsize=(7, 7), dpi=120)
    draw_grid(grid, ax, map_frame)
    if map_frame is not None:
        half = scenario.house.size_m / 2 + 0.5
        ax.set_xlim(-half, half)
        ax.set_ylim(-half, half)
    for w in scenario.house.walls:
        rect = patches.Rectangle((-w.length_m / 2, -w.thickness_m / 2), w.length_m, w.thickness_m,
                                 fill=False, edgecolor="#1971c2", linewidth=0.4, alpha=0.6)
        rect.set_transform(Affine2D().rotate_deg(w.yaw_deg).translate(*w.center_xy) + ax.transData)
        ax.add_patch(rect)
    ax.plot(true_path[0], true_path[1], color="#e8590c", linewidth=1.0, label="driven (true)")
    ax.plot(estimated_path[0], estimated_path[1], color="#1971c2", linewidth=0.8, linestyle="--",
            label="driven (estimated)")
    draw_robot(ax, true_path[0, 0], true_path[1, 0], true_path[2, 0], label="start")
    ax.legend(loc="upper right", fontsize=7)
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_title(title or scenario.name, fontsize=9)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


def save_pose_error_picture(times_s, position_errors_m, yaw_errors_rad, path, title: str = "") -> None:
    """The estimate's position error (cm) and yaw error (deg) against the simulated time."""
    fig, (top, bottom) = plt.subplots(2, 1, figsize=(7, 4), dpi=120, sharex=True)
    top.plot(times_s, np.asarray(position_errors_m) * 100, color="#1971c2", linewidth=0.8)
    top.set_ylabel("position error (cm)")
    bottom.plot(times_s, np.degrees(yaw_errors_rad), color="#e8590c", linewidth=0.8)
    bottom.set_ylabel("yaw error (deg)")
    bottom.set_xlabel("simulated time (s)")
    for ax in (top, bottom):
        ax.grid(alpha=0.3)
    top.set_title(title, fontsize=9)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


ROLE_OF_SEEN = {"empty": ("target (empty)", "#1864ab"), "spread": ("objects spread", "#2b8a3e"),
                "packed": ("objects packed", "#c92a2a")}


def save_tables_picture(grid, manipulation, path, title: str = "") -> None:
    """What the robot found: the map with the tables it detected (and what the camera made of
    each), and a close-up of each table with the points seen above its top, coloured by the
    object they were clustered into (the course's figures)."""
    tables = manipulation.tables
    fig, axes = plt.subplots(1, 1 + max(len(tables), 1), figsize=(4 + 3 * max(len(tables), 1), 4), dpi=120,
                             gridspec_kw={"width_ratios": [4 / 3] + [1] * max(len(tables), 1)})
    ax = axes[0]
    draw_grid(grid, ax)
    for i, t in enumerate(tables):
        label, colour = ROLE_OF_SEEN.get(manipulation.roles.get(i), ("not looked at", "#868e96"))
        ax.add_patch(patches.Circle(t.center_xy, t.radius_m, fill=False, edgecolor=colour, linewidth=1.5))
        ax.annotate(f"{i}: {label}", t.center_xy, xytext=(0, 12 if i % 2 == 0 else -18), textcoords="offset points",
                    ha="center", fontsize=7, color=colour)
    ax.set_aspect("equal")
    ax.set_title(title or "tables found", fontsize=9)
    for i, t in enumerate(tables):
        ax = axes[1 + i]
        cx, cy = t.center_xy
        ax.add_patch(patches.Circle((cx, cy), t.radius_m, facecolor="#f1ede4", edgecolor="#495057"))
        points = manipulation.table_points.get(i)
        if points is not None and len(points):
            ax.scatter(points[:, 0], points[:, 1], s=1, c=points[:, 2], cmap="viridis")
        if i == manipulation.source:
            for k, o in enumerate(manipulation.objects_seen):
                marker = "s" if o.shape == "box" else "o"
                ax.plot(o.center_xyz[0], o.center_xyz[1], marker, markersize=9, fillstyle="none", color="#e8590c")
                ax.annotate(f"{k} {o.shape}\nh {o.height_m * 100:.0f} cm", o.center_xyz[:2], xytext=(6, 4),
                            textcoords="offset points", fontsize=5)
        label, colour = ROLE_OF_SEEN.get(manipulation.roles.get(i), ("not looked at", "#868e96"))
        ax.set_title(f"table {i}: {label}", fontsize=8, color=colour)
        ax.set_xlim(cx - 0.5, cx + 0.5)
        ax.set_ylim(cy - 0.5, cy + 0.5)
        ax.set_aspect("equal")
        ax.tick_params(labelsize=6)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
