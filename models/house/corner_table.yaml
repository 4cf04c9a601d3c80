# A house whose target table stands in a corner, its rim 0.3 m from two walls: the base
# reaches only part of its rim (the chassis is 0.38 m wide), and all ten objects must still
# find a spot there (mission/place_plan.py packs them).
# World frame: x east, y north, z up, metres; yaw in degrees about +z. Ground truth only.
name: corner_table
description: >
  9 x 9 m, a wall across the middle with a 2.9 m opening at its east end; tables 1 (easy) and 2
  (packed) in the south room with the course's object sets, the target table in the north room's
  north-east corner, its rim 0.3 m from the north and east walls.
house:
  size_m: 9.0
  walls:
  - {name: North, center_xy: [0.0, 4.45], yaw_deg: 0, length_m: 9.0}
  - {name: South, center_xy: [0.0, -4.45], yaw_deg: 0, length_m: 9.0}
  - {name: East, center_xy: [4.45, 0.0], yaw_deg: 90, length_m: 9.0}
  - {name: West, center_xy: [-4.45, 0.0], yaw_deg: 90, length_m: 9.0}
  - {name: Middle, center_xy: [-1.5, 0.5], yaw_deg: 0, length_m: 6.0}
  tables:
  - {name: Table1, center_xy: [-2.5, -2.5], role: easy}
  - {name: Table2, center_xy: [0.0, -2.5], role: hard}
  # Rim 0.3 m from the walls' inner faces (x = y = 4.4): centre 4.4 - 0.3 - 0.4.
  - {name: TargetTable, center_xy: [3.7, 3.7], role: target}
  objects:
  # Table 1: five upright objects near the rim (house_2022's, moved with their table).
  - {name: redRectangle, table: Table1, shape: box, size_m: [0.05, 0.05, 0.06], mass_kg: 0.150,
     color_rgba: [0.85, 0.12, 0.10, 1], xyz_m: [-2.250, -2.300, 0.215], rpy_deg: [0, 0, 20]}
  - {name: yellowRectangle, table: Table1, shape: box, size_m: [0.05, 0.05, 0.12], mass_kg: 0.300,
     color_rgba: [0.95, 0.85, 0.10, 1], xyz_m: [-2.500, -2.150, 0.245], rpy_deg: [0, 0, 0]}
  - {name: greenRectangle, table: Table1, shape: box, size_m: [0.05, 0.05, 0.06], mass_kg: 0.150,
     color_rgba: [0.10, 0.70, 0.20, 1], xyz_m: [-2.775, -2.650, 0.215], rpy_deg: [0, 0, 70]}
  - {name: redCylinder, table: Table1, shape: cylinder, size_m: [0.05, 0.05, 0.10], mass_kg: 0.196,
     color_rgba: [0.85, 0.12, 0.10, 1], xyz_m: [-2.700, -2.225, 0.235], rpy_deg: [0, 0, 0]}
  - {name: blueCylinder, table: Table1, shape: cylinder, size_m: [0.05, 0.05, 0.06], mass_kg: 0.118,
     color_rgba: [0.10, 0.30, 0.90, 1], xyz_m: [-2.850, -2.425, 0.215], rpy_deg: [0, 0, 0]}
  # Table 2: five objects packed together, two lying, one tilted (house_2022's, moved likewise).
  - {name: blueRectangle, table: Table2, shape: box, size_m: [0.05, 0.05, 0.14], mass_kg: 0.175,
     color_rgba: [0.10, 0.30, 0.90, 1], xyz_m: [-0.025, -2.315, 0.210], rpy_deg: [180, 90, 180]}
  - {name: yellowCylinder, table: Table2, shape: cylinder, size_m: [0.05, 0.05, 0.06], mass_kg: 0.118,
     color_rgba: [0.95, 0.85, 0.10, 1], xyz_m: [0.027, -2.250, 0.215], rpy_deg: [0, 0, 0]}
  - {name: purpleCylinder, table: Table2, shape: cylinder, size_m: [0.05, 0.05, 0.10], mass_kg: 0.196,
     color_rgba: [0.55, 0.20, 0.70, 1], xyz_m: [-0.083, -2.250, 0.235], rpy_deg: [0, 0, 0]}
  - {name: purpleRectangle, table: Table2, shape: box, size_m: [0.05, 0.05, 0.06], mass_kg: 0.150,
     color_rgba: [0.55, 0.20, 0.70, 1], xyz_m: [-0.025, -2.178, 0.210], rpy_deg: [180, 90, 180]}
  - {name: whiteRectangle, table: Table2, shape: box, size_m: [0.05, 0.05, 0.08], mass_kg: 0.200,
     color_rgba: [0.95, 0.95, 0.95, 1], xyz_m: [-0.025, -2.250, 0.233], rpy_deg: [45, 0, 0]}
  beacons:
  - {name: Beacon1, xyz_m: [0.0, -4.3, 0.05]}
  - {name: Beacon2, xyz_m: [4.3, -1.0, 0.05]}
  - {name: Beacon3, xyz_m: [-4.3, 3.0, 0.05]}
robot_start:
  xy_m: [-1.25, -1.0]
  yaw_deg: -90
