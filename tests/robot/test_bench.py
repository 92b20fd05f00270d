"""The robot's bench on the simulated arm and camera: the maps the simulation makes, and the paper's bin picking
rehearsed as on the robot, the bins swapping once the source is empty."""

import numpy as np

from romannet.envs import ManipulationEnv
from romannet.robot.bench import RobotBench
from romannet.robot.simulated import SimArm, SimCamera, SimWorld
from romannet.sim.actions import PixelAction
from romannet.tasks import make_task
from romannet.tasks.bin_picking import region_cells


def simulated_robot(robot, config, seed):
    world = SimWorld(robot, config.sim, seed=seed)
    make_task("bin-picking", objects=2).reset(world.bench)
    return world, RobotBench(robot, config.sim.heightmap, SimCamera(world), SimArm(world, robot))


def test_the_benchs_maps_are_the_simulations_in_the_base_frame(robot, bin_config):
    world, bench = simulated_robot(robot, bin_config, seed=0)
    observed, simulated = bench.observe(), world.bench.observe()
    np.testing.assert_allclose(observed.height, simulated.height, atol=1e-4)
    assert np.abs(observed.color.astype(int) - simulated.color).max() <= 1
    shift = np.subtract(bench.grid.cell_center(0, 0), world.bench.grid.cell_center(0, 0))
    np.testing.assert_allclose(shift, [-robot.sim.base[0], -robot.sim.base[1]])
    world.close()


def test_on_the_simulated_robot_the_bins_swap_once_the_source_is_empty(robot, bin_config):
    world, bench = simulated_robot(robot, bin_config, seed=3)
    env = ManipulationEnv(make_task("bin-picking", objects=2), bench=bench, rotations=8)
    observation, info = env.reset(seed=0)
    task = env.task
    first = task.source
    terminated = False
    for _ in range(8):  # the source bin's highest cell, then the destination's centre
        insides = task.insides(bench.config.workspace)
        if observation["holding"]:
            (x_low, y_low), (x_high, y_high) = insides[task.destination]
            row, col = bench.grid.cell_of((x_low + x_high) / 2, (y_low + y_high) / 2)
            action = PixelAction("place", 0, row, col)
        else:
            height = np.where(region_cells(bench.grid, insides[task.source]), observation["height"], -1.0)
            action = PixelAction("pick", 0, *np.unravel_index(int(np.argmax(height)), height.shape))
        observation, _, terminated, _, info = env.step(action)
        assert info["sub_task_success"], info["outcome"]
        if terminated:
            break
    assert terminated and info["progress"] == 1.0
    env.reset(seed=1)  # the next trial: nothing is laid out, the full bin is the source now
    assert task.source == 1 - first and info["progress"] == 1.0
    world.close()
