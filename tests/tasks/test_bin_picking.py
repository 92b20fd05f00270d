"""The paper's real-world bin picking in the simulation (on the simulated robot: tests/robot/test_bench.py)."""

import gymnasium
import pytest

from romannet.envs import ENV_IDS, ManipulationEnv
from romannet.envs.policies import make_scripted_policy
from romannet.errors import RomannetError
from romannet.sim.actions import PixelAction
from romannet.tasks import TASKS, make_task


def test_bin_picking_is_registered_and_runs_on_a_robot():
    assert ENV_IDS["bin-picking"] == "romannet/BinPicking-v0" and ENV_IDS["bin-picking"] in gymnasium.registry
    assert [name for name, task in TASKS.items() if task.on_robot] == ["bin-picking"]
    assert make_task("bin-picking").primitives == ("pick", "place")
    with pytest.raises(RomannetError, match="at least 1 object"):
        make_task("bin-picking", objects=0)


def test_the_oracle_empties_the_source_bin_into_the_other():
    env = ManipulationEnv("bin-picking", preset="cpu", objects=3)
    observation, info = env.reset(seed=1)
    task = env.task
    assert info["progress"] == 0.0 and task.ideal_actions == 2 * len(task._objects_in(env.bench, task.source))
    oracle = make_scripted_policy("oracle", env)
    terminated = truncated = False
    outcomes = []
    while not (terminated or truncated):
        observation, _, terminated, truncated, info = env.step(oracle.act(observation, info))
        outcomes.append((info["primitive"], info["sub_task_success"]))
    assert terminated and all(success for _, success in outcomes) and info["progress"] == 1.0
    assert task.empty(env.bench, task.source) and not task.empty(env.bench, task.destination)
    env.close()


def test_a_place_back_into_the_source_bin_is_no_success():
    env = ManipulationEnv("bin-picking", preset="cpu", objects=2)
    observation, info = env.reset(seed=0)
    pick = env.action_grid.nearest(env.task.oracle(env.bench, env.action_grid.snap))
    observation, _, _, _, info = env.step(pick)
    assert info["sub_task_success"] and observation["holding"] == 1
    (x_low, y_low), (x_high, y_high) = env.task.insides(env.bench.config.workspace)[env.task.source]
    row, col = env.bench.grid.cell_of((x_low + x_high) / 2, (y_low + y_high) / 2)
    _, _, _, _, info = env.step(PixelAction("place", 0, row, col))
    assert info["executed"] and not info["sub_task_success"]
    env.close()
