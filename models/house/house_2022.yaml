# The course's reference house (2021-22 edition); docs/robot.md describes it.
# World frame: x east, y north, z up, metres; yaw in degrees about +z.
# Ground truth only: the robot's program discovers all of this with its sensors.
name: house_2022
description: >
  The youBot project's house: a 15 x 15 m closed floor, a south room with the start and
  tables 1 (easy) and 2 (packed), a west room with the target table, an east snake of corridors.
house:
  size_m: 15.0
  walls:
  - {name: Wall1, center_xy: [0.0, 7.45], yaw_deg: 0, length_m: 15.0}
  - {name: Wall2, center_xy: [0.0, -7.45], yaw_deg: 0, length_m: 15.0}
  - {name: Wall3, center_xy: [7.45, 0.0], yaw_deg: 90, length_m: 15.0}
  - {name: Wall4, center_xy: [-7.45, 0.0], yaw_deg: 90, length_m: 15.0}
  - {name: Wall5, center_xy: [-5.5, -3.5], yaw_deg: 0, length_m: 4.0}
  - {name: Wall6, center_xy: [-0.5, -3.5], yaw_deg: 0, length_m: 2.0}
  - {name: Wall7, center_xy: [5.0, -3.5], yaw_deg: 0, length_m: 5.0}
  - {name: Wall8, center_xy: [2.0, 0.5], yaw_deg: 0, length_m: 7.0}
  - {name: Wall9, center_xy: [4.0, 3.5], yaw_deg: 0, length_m: 7.0}
  - {name: Wall10, center_xy: [-1.5, 1.0], yaw_deg: 90, length_m: 9.0}
  tables:
  - {name: Table1, center_xy: [-3.0, -6.0], role: easy}
  - {name: Table2, center_xy: [-1.0, -6.0], role: hard}
  - {name: TargetTable, center_xy: [-4.5, 2.0], role: target}
  objects:
  # Table 1: five upright objects near the rim.
  - {name: redRectangle, table: Table1, shape: box, size_m: [0.05, 0.05, 0.06], mass_kg: 0.150,
     color_rgba: [0.85, 0.12, 0.10, 1], xyz_m: [-2.750, -5.800, 0.215], rpy_deg: [0, 0, 20]}
  - {name: yellowRectangle, table: Table1, shape: box, size_m: [0.05, 0.05, 0.12], mass_kg: 0.300,
     color_rgba: [0.95, 0.85, 0.10, 1], xyz_m: [-3.000, -5.650, 0.245], rpy_deg: [0, 0, 0]}
  - {name: greenRectangle, table: Table1, shape: box, size_m: [0.05, 0.05, 0.06], mass_kg: 0.150,
     color_rgba: [0.10, 0.70, 0.20, 1], xyz_m: [-3.275, -6.150, 0.215], rpy_deg: [0, 0, 70]}
  - {name: redCylinder, table: Table1, shape: cylinder, size_m: [0.05, 0.05, 0.10], mass_kg: 0.196,
     color_rgba: [0.85, 0.12, 0.10, 1], xyz_m: [-3.200, -5.725, 0.235], rpy_deg: [0, 0, 0]}
  - {name: blueCylinder, table: Table1, shape: cylinder, size_m: [0.05, 0.05, 0.06], mass_kg: 0.118,
     color_rgba: [0.10, 0.30, 0.90, 1], xyz_m: [-3.350, -5.925, 0.215], rpy_deg: [0, 0, 0]}
  # Table 2: five objects packed together, two lying, one tilted.
  - {name: blueRectangle, table: Table2, shape: box, size_m: [0.05, 0.05, 0.14], mass_kg: 0.175,
     color_rgba: [0.10, 0.30, 0.90, 1], xyz_m: [-1.025, -5.815, 0.210], rpy_deg: [180, 90, 180]}
  - {name: yellowCylinder, table: Table2, shape: cylinder, size_m: [0.05, 0.05, 0.06], mass_kg: 0.118,
     color_rgba: [0.95, 0.85, 0.10, 1], xyz_m: [-0.973, -5.750, 0.215], rpy_deg: [0, 0, 0]}
  - {name: purpleCylinder, table: Table2, shape: cylinder, size_m: [0.05, 0.05, 0.10], mass_kg: 0.196,
     color_rgba: [0.55, 0.20, 0.70, 1], xyz_m: [-1.083, -5.750, 0.235], rpy_deg: [0, 0, 0]}
  - {name: purpleRectangle, table: Table2, shape: box, size_m: [0.05, 0.05, 0.06], mass_kg: 0.150,
     color_rgba: [0.55, 0.20, 0.70, 1], xyz_m: [-1.025, -5.678, 0.210], rpy_deg: [180, 90, 180]}
  - {name: whiteRectangle, table: Table2, shape: box, size_m: [0.05, 0.05, 0.08], mass_kg: 0.200,
     color_rgba: [0.95, 0.95, 0.95, 1], xyz_m: [-1.025, -5.750, 0.233], rpy_deg: [45, 0, 0]}
  beacons:
  - {name: Beacon1, xyz_m: [0.0, -7.3, 0.05]}
  - {name: Beacon2, xyz_m: [7.3, 0.0, 0.05]}
  - {name: Beacon3, xyz_m: [-7.3, 5.0, 0.05]}
robot_start:
  xy_m: [-2.125, -4.975]
  yaw_deg: -90
