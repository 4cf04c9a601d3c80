"""The Mapper system alone, through its ports: a scan of a straight wall fixed on the lidar's
inputs, the estimate on `pose` and `covariance`, a Simulator of the mapper advanced past its tick,
and the `grid` output read back."""

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator

from youbot_drake import ticks
from youbot_drake.autonomy.mapping.mapper import Mapper, MapperSettings, sensor_pose
from youbot_drake.autonomy.mapping.occupancy_grid import OccupancyGrid

PERIOD = 0.05
NUM_RAYS = 512
INPUTS = {"pose": 3, "covariance": 9, "hokuyo.ranges": NUM_RAYS, "hokuyo.angles": NUM_RAYS, "hokuyo.hit": NUM_RAYS}
OUTPUTS = {"grid", "tick_seconds"}
POSE = np.array([1.0, -0.5, 0.0])
WALL_X = 3.02  # inside a cell (cell edges lie on multiples of 0.05 m from -8 m)
ANGLES = np.linspace(-1.0, 1.0, NUM_RAYS)  # every ray meets the wall within 3.3 m
SHARP = np.diag([1e-4, 1e-4, 1e-4]).ravel()  # 1.4 cm position std
WIDE = np.diag([0.04, 0.04, 1e-4]).ravel()  # 0.28 m: above the mapper's 0.15 m


def wall_scan(pose=POSE):
    """Exact ranges from the lidar at `pose` to the wall x = WALL_X, and the points hit (world)."""
    x, y, yaw = sensor_pose(pose)
    ranges = (WALL_X - x) / np.cos(yaw + ANGLES)
    hits = np.column_stack([x + ranges * np.cos(yaw + ANGLES), y + ranges * np.sin(yaw + ANGLES)])
    return ranges, hits


class Bench:
    def __init__(self, covariance=SHARP, pose=POSE, settings=MapperSettings()):
        self.mapper = Mapper(PERIOD, settings=settings)
        self.simulator = Simulator(self.mapper)
        self.context = self.simulator.get_mutable_context()
        ranges, self.hits = wall_scan()
        for name, value in (("pose", pose), ("covariance", covariance), ("hokuyo.ranges", ranges),
                            ("hokuyo.angles", ANGLES), ("hokuyo.hit", np.ones(NUM_RAYS))):
            self.mapper.GetInputPort(name).FixValue(self.context, value)
        self.simulator.Initialize()

    def grid(self, context=None) -> OccupancyGrid:
        return self.mapper.GetOutputPort("grid").Eval(context or self.context)

    def advance_past_tick(self, k=0):
        self.simulator.AdvanceTo(k * PERIOD + ticks.MAPPER_S + 1e-4)


def cells(grid, xy):
    rows, cols = grid.world_to_cell(np.asarray(xy)).T
    return rows, cols


def test_ports_and_outputs_come_from_state_only():
    mapper = Mapper(PERIOD)
    assert {mapper.get_input_port(i).get_name(): mapper.get_input_port(i).size()
            for i in range(mapper.num_input_ports())} == INPUTS
    assert {mapper.get_output_port(j).get_name() for j in range(mapper.num_output_ports())} == OUTPUTS
    for i in range(mapper.num_input_ports()):
        for j in range(mapper.num_output_ports()):
            assert not mapper.HasDirectFeedthrough(i, j)


def test_nothing_is_drawn_before_the_mappers_tick():
    bench = Bench()
    bench.simulator.AdvanceTo(ticks.MAPPER_S - 1e-4)
    assert bench.grid().unknown().all()


def test_the_scan_draws_the_wall_occupied_and_the_floor_before_it_free():
    bench = Bench()
    bench.advance_past_tick()
    grid = bench.grid()
    occupied, free, unknown = grid.occupied(), grid.free(), grid.unknown()
    assert occupied[cells(grid, bench.hits)].all()  # every ray's end cell
    # Every occupied cell lies on the wall's column of cells: nothing else was drawn occupied.
    rows, cols = np.nonzero(occupied)
    np.testing.assert_allclose(grid.cell_to_world(np.column_stack([rows, cols]))[:, 0], 3.025)
    # Half-way along each ray the floor is free; 0.5 m past the wall it was never seen.
    sx, sy, _ = sensor_pose(POSE)
    halfway = (np.array([sx, sy]) + bench.hits) / 2
    assert free[cells(grid, halfway)].all()
    assert unknown[cells(grid, bench.hits + [0.5, 0.0])].all()
    # Behind the robot (the lidar's blind side) only the footprint is cleared, the robot stands on it.
    assert free[cells(grid, [POSE[:2]])].all()
    assert unknown[cells(grid, [POSE[:2] - [0.8, 0.0]])].all()


def test_interleaved_periods_draw_every_other_ray_in_turn():
    settings = MapperSettings(ray_interleave=2)
    bench = Bench(settings=settings)
    ranges, _ = wall_scan()
    expected = OccupancyGrid(settings.grid)
    drawn = []
    for k, first in enumerate((0, 1)):  # the even rays, then the odd ones
        bench.advance_past_tick(k)
        expected.update_scan(sensor_pose(POSE), ANGLES[first::2], ranges[first::2], np.ones(NUM_RAYS // 2),
                             settings.max_range_m)
        expected.clear_disc(POSE[:2], settings.footprint_radius_m)
        drawn.append(bench.grid().logodds.copy())
        np.testing.assert_array_equal(drawn[-1], expected.logodds)
    every_ray = Bench()
    every_ray.advance_past_tick(0)
    assert not np.array_equal(every_ray.grid().logodds, drawn[0])  # half the rays drew less


def test_a_ray_interleave_below_one_is_refused():
    with pytest.raises(ValueError, match="ray_interleave"):
        Mapper(PERIOD, settings=MapperSettings(ray_interleave=0))


def test_no_scan_is_drawn_while_the_estimate_is_wide_or_missing():
    for covariance, pose in ((WIDE, POSE), (SHARP, np.full(3, np.nan))):
        bench = Bench(covariance, pose)
        for k in range(3):
            bench.advance_past_tick(k)
        assert bench.grid().unknown().all()


def test_once_the_estimate_sharpens_the_next_tick_draws():
    bench = Bench(WIDE)
    bench.advance_past_tick(0)
    assert bench.grid().unknown().all()
    bench.mapper.GetInputPort("covariance").FixValue(bench.context, SHARP)
    assert bench.grid().unknown().all()  # the output is the state: it waits for the tick
    bench.advance_past_tick(1)
    assert bench.grid().occupied().sum() > 0


def test_an_update_does_not_touch_an_earlier_context():
    bench = Bench()
    before = bench.context.Clone()
    bench.advance_past_tick()
    assert bench.grid(before).unknown().all()
    assert not bench.grid().unknown().all()


def test_initial_grid_is_the_start_and_the_mapper_goes_on_drawing_into_it():
    start = OccupancyGrid(MapperSettings().grid)
    far_cell = tuple(start.world_to_cell([-5.0, 5.0]))
    start.logodds[far_cell] = 3.0  # a wall an earlier run saw
    mapper = Mapper(PERIOD, initial_grid=start)
    simulator = Simulator(mapper)
    context = simulator.get_mutable_context()
    ranges, hits = wall_scan()
    for name, value in (("pose", POSE), ("covariance", SHARP), ("hokuyo.ranges", ranges),
                        ("hokuyo.angles", ANGLES), ("hokuyo.hit", np.ones(NUM_RAYS))):
        mapper.GetInputPort(name).FixValue(context, value)
    simulator.AdvanceTo(ticks.MAPPER_S + 1e-4)
    grid = mapper.GetOutputPort("grid").Eval(context)
    assert grid.occupied()[far_cell]
    assert grid.occupied()[cells(grid, hits)].all()


def test_the_tick_time_is_recorded_on_its_port_every_tick_drawn_or_not():
    bench = Bench(WIDE)
    assert bench.mapper.GetOutputPort("tick_seconds").Eval(bench.context)[0] == 0.0
    bench.advance_past_tick()
    assert bench.mapper.GetOutputPort("tick_seconds").Eval(bench.context)[0] > 0.0
