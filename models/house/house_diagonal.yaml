# A second 15 x 15 m house, as the course's final demo did: walls moved, one wall diagonal,
# the target table elsewhere. Nothing of the robot's program may depend on house_2022.
name: house_diagonal
description: >
  A central hall with a diagonal wall, a north-east room, a long west corridor; tables 1 and 2
  in the south-east, the target table in the north-west corner.
house:
  size_m: 15.0
  walls:
  - {name: Wall1, center_xy: [0.0, 7.45], yaw_deg: 0, length_m: 15.0}
  - {name: Wall2, center_xy: [0.0, -7.45], yaw_deg: 0, length_m: 15.0}
  - {name: Wall3, center_xy: [7.45, 0.0], yaw_deg: 90, length_m: 15.0}
  - {name: Wall4, center_xy: [-7.45, 0.0], yaw_deg: 90, length_m: 15.0}
  - {name: WestCorridor, center_xy: [-4.5, -1.0], yaw_deg: 90, length_m: 10.0}
  - {name: Diagonal, center_xy: [0.0, 1.0], yaw_deg: 35, length_m: 5.0}
  - {name: NorthEastRoom, center_xy: [4.0, 3.0], yaw_deg: 0, length_m: 6.9}
  - {name: SouthRoom, center_xy: [1.5, -3.0], yaw_deg: 0, length_m: 6.0}
  - {name: NorthStub, center_xy: [1.5, 6.15], yaw_deg: 90, length_m: 2.5}
  tables:
  - {name: Table1, center_xy: [2.5, -5.5], role: easy}
  - {name: Table2, center_xy: [5.0, -5.5], role: hard}
  - {name: TargetTable, center_xy: [-6.2, 6.0], role: target}
  objects:
  - {name: redRectangle, table: Table1, shape: box, size_m: [0.05, 0.05, 0.06], mass_kg: 0.150,
     color_rgba: [0.85, 0.12, 0.10, 1], xyz_m: [2.75, -5.30, 0.215], rpy_deg: [0, 0, 20]}
  - {name: yellowRectangle, table: Table1, shape: box, size_m: [0.05, 0.05, 0.12], mass_kg: 0.300,
     color_rgba: [0.95, 0.85, 0.10, 1], xyz_m: [2.50, -5.15, 0.245], rpy_deg: [0, 0, 0]}
  - {name: greenRectangle, table: Table1, shape: box, size_m: [0.05, 0.05, 0.06], mass_kg: 0.150,
     color_rgba: [0.10, 0.70, 0.20, 1], xyz_m: [2.225, -5.65, 0.215], rpy_deg: [0, 0, 70]}
  - {name: redCylinder, table: Table1, shape: cylinder, size_m: [0.05, 0.05, 0.10], mass_kg: 0.196,
     color_rgba: [0.85, 0.12, 0.10, 1], xyz_m: [2.30, -5.225, 0.235], rpy_deg: [0, 0, 0]}
  - {name: blueCylinder, table: Table1, shape: cylinder, size_m: [0.05, 0.05, 0.06], mass_kg: 0.118,
     color_rgba: [0.10, 0.30, 0.90, 1], xyz_m: [2.15, -5.425, 0.215], rpy_deg: [0, 0, 0]}
  # Table 2: five objects packed together, two lying, one tilted.
  - {name: blueRectangle, table: Table2, shape: box, size_m: [0.05, 0.05, 0.14], mass_kg: 0.175,
     color_rgba: [0.10, 0.30, 0.90, 1], xyz_m: [4.975, -5.315, 0.210], rpy_deg: [180, 90, 180]}
  - {name: yellowCylinder, table: Table2, shape: cylinder, size_m: [0.05, 0.05, 0.06], mass_kg: 0.118,
     color_rgba: [0.95, 0.85, 0.10, 1], xyz_m: [5.027, -5.250, 0.215], rpy_deg: [0, 0, 0]}
  - {name: purpleCylinder, table: Table2, shape: cylinder, size_m: [0.05, 0.05, 0.10], mass_kg: 0.196,
     color_rgba: [0.55, 0.20, 0.70, 1], xyz_m: [4.917, -5.250, 0.235], rpy_deg: [0, 0, 0]}
  - {name: purpleRectangle, table: Table2, shape: box, size_m: [0.05, 0.05, 0.06], mass_kg: 0.150,
     color_rgba: [0.55, 0.20, 0.70, 1], xyz_m: [4.975, -5.178, 0.210], rpy_deg: [180, 90, 180]}
  - {name: whiteRectangle, table: Table2, shape: box, size_m: [0.05, 0.05, 0.08], mass_kg: 0.200,
     color_rgba: [0.95, 0.95, 0.95, 1], xyz_m: [4.975, -5.250, 0.233], rpy_deg: [45, 0, 0]}
  beacons:
  - {name: Beacon1, xyz_m: [0.0, -7.3, 0.05]}
  - {name: Beacon2, xyz_m: [7.3, 0.0, 0.05]}
  - {name: Beacon3, xyz_m: [-7.3, 5.0, 0.05]}
robot_start:
  xy_m: [0.0, -5.0]
  yaw_deg: 180
