"""The sensors' cost per reading in house_2022: a lidar scan (cast rays), a 32 x 32 depth
capture and a 512 x 512 colour capture (rendered).

    python -m benchmarks.sensor_speed [--calls 200] [--out out/bench]

The youBot stands at its start and turns on the spot between readings (a new pose each call,
the scene graph's poses brought up to date before the clock starts, as a plant step leaves
them), so each reading is one full render of a changed scene through the system's own update,
as in a simulation: it includes reading the shapes' poses (lidar) or bringing the camera's
renderer up to date (the objects rest, the robot is not in it, so nothing is registered
again). Medians
of many calls after a warm-up; the first frame (VTK's set-up) is reported on its own.
Target: a lidar scan under 3 ms (the robot's whole control tick has 50 ms).
"""

import argparse
import math
import statistics
import time

import numpy as np
from pydrake.multibody.plant import AddMultibodyPlant
from pydrake.systems.framework import DiagramBuilder

from youbot_drake import youbot_model as ym
from youbot_drake.station.scenario import load_scenario
from youbot_drake.station.sensors.camera import CameraSettings, add_camera
from youbot_drake.station.sensors.lidar import LidarSettings, add_lidar
from youbot_drake.station.sensors.rendering import SensorRenderer
from youbot_drake.station.station import add_world, set_start_pose

from benchmarks.report import write_report

TARGETS_MS = {"lidar_scan_ms": 3.0}
WARM_UP_CALLS = 10


def build():
    scenario = load_scenario("house_2022")
    builder = DiagramBuilder()
    plant, scene_graph = AddMultibodyPlant(scenario.plant_config, builder)
    youbot = add_world(plant, scenario)
    plant.Finalize()
    set_start_pose(plant, youbot, scenario)
    renderer = SensorRenderer(plant, scene_graph, youbot)  # shared by the cameras
    systems = {
        "lidar_scan_ms": add_lidar(builder, plant, scene_graph, youbot, LidarSettings()),
        "depth_capture_32x32_ms": add_camera(builder, plant, scene_graph, youbot,
                                             CameraSettings(color=False, mode="continuous"),
                                             name="youbot.camera_depth", renderer=renderer),
        "color_capture_512x512_ms": add_camera(builder, plant, scene_graph, youbot,
                                               CameraSettings(color=True, mode="continuous"),
                                               name="youbot.camera_color", renderer=renderer),
    }
    diagram = builder.Build()
    return diagram, plant, scene_graph, youbot, systems


def time_readings(diagram, plant, scene_graph, youbot, system, calls: int) -> dict:
    context = diagram.CreateDefaultContext()
    plant_context = plant.GetMyMutableContextFromRoot(context)
    scene_context = scene_graph.GetMyContextFromRoot(context)
    system_context = system.GetMyMutableContextFromRoot(context)
    yaw_joint = plant.GetJointByName(ym.BASE_YAW, youbot)
    start_yaw = yaw_joint.get_angle(plant_context)
    body_frame = plant.GetBodyFrameIdOrThrow(plant.GetBodyByName(ym.BASE_LINK, youbot).index())
    start = time.perf_counter()
    system.ExecuteForcedEvents(system_context)
    first_s = time.perf_counter() - start
    times = []
    for k in range(WARM_UP_CALLS + calls):
        yaw_joint.set_angle(plant_context, start_yaw + 2 * math.pi * k / 37)
        # Poses up to date, as a plant step leaves them (contact needs them): not timed.
        scene_graph.get_query_output_port().Eval(scene_context).GetPoseInWorld(body_frame)
        start = time.perf_counter()
        system.ExecuteForcedEvents(system_context)
        times.append(time.perf_counter() - start)
    ms = np.array(times[WARM_UP_CALLS:]) * 1e3
    return {"median": statistics.median(ms), "p10": float(np.percentile(ms, 10)),
            "p90": float(np.percentile(ms, 90)), "calls": calls, "first_frame_s": first_s}


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--calls", type=int, default=200)
    parser.add_argument("--out", default="out/bench")
    args = parser.parse_args(argv)
    diagram, plant, scene_graph, youbot, systems = build()
    results = {}
    for label, system in systems.items():
        calls = args.calls if "color" not in label else max(args.calls // 4, 10)
        results[label] = time_readings(diagram, plant, scene_graph, youbot, system, calls)
    print("sensors in house_2022, ms per reading (median, p10-p90, first frame):")
    for label, r in results.items():
        target = TARGETS_MS.get(label)
        verdict = "" if target is None else f"   target < {target:g} ms: {'met' if r['median'] < target else 'MISSED'}"
        print(f"  {label:26s} {r['median']:6.2f}  ({r['p10']:.2f}-{r['p90']:.2f}, {r['calls']} calls; "
              f"first {r['first_frame_s']:.2f} s){verdict}")
    print("  (the colour capture includes its 32 x 32 depth capture)")
    results["targets_ms"] = TARGETS_MS
    write_report(args.out, "sensor_speed", results)


if __name__ == "__main__":
    main()
