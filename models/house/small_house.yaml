# A small closed house for short integration runs: two rooms joined by a doorway, one table.
name: small_house
description: >
  6 x 6 m, a wall across the middle with a 1.6 m doorway, a round table in the north room.
  Explored in well under a minute of simulated time.
house:
  size_m: 6.0
  walls:
  - {name: North, center_xy: [0.0, 2.95], yaw_deg: 0, length_m: 6.0}
  - {name: South, center_xy: [0.0, -2.95], yaw_deg: 0, length_m: 6.0}
  - {name: East, center_xy: [2.95, 0.0], yaw_deg: 90, length_m: 6.0}
  - {name: West, center_xy: [-2.95, 0.0], yaw_deg: 90, length_m: 6.0}
  - {name: MiddleWest, center_xy: [-1.6, 0.0], yaw_deg: 0, length_m: 2.8}
  - {name: MiddleEast, center_xy: [2.0, 0.0], yaw_deg: 0, length_m: 2.0}
  tables:
  - {name: Table, center_xy: [1.2, 1.6], role: target}
  beacons:
  - {name: Beacon1, xyz_m: [0.0, -2.8, 0.05]}
  - {name: Beacon2, xyz_m: [2.8, 0.6, 0.05]}
  - {name: Beacon3, xyz_m: [-2.8, 2.0, 0.05]}
robot_start:
  xy_m: [-1.5, -1.5]
  yaw_deg: 0
