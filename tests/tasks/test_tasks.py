import math

import numpy as np
import pytest

from romannet.errors import RomannetError
from romannet.sim.workbench import Workbench
from romannet.tasks import make_task
from romannet.tasks.base import CONSECUTIVE_FAILURES_CUTOFF, WorldAction
from romannet.tasks.config import TaskConfig


@pytest.fixture
def bench(cpu_sim):
    with Workbench(cpu_sim, seed=0) as workbench:
        yield workbench


def identity(action: WorldAction) -> WorldAction:
    return action


def test_unknown_task_and_bad_options_are_refused():
    with pytest.raises(RomannetError, match="unknown task 'stacking'"):
        make_task("stacking")
    with pytest.raises(RomannetError, match="goal height must be between 2"):
        make_task("block-stacking", goal_height=1)
    with pytest.raises(RomannetError, match="at least 1 object"):
        make_task("clutter-removal", objects=0)


def test_clutter_progress_counts_picked_blocks_and_picked_blocks_leave(bench):
    task = make_task("clutter-removal", objects=3)
    assert task.reset(bench) == "clutter-3"
    assert task.ideal_actions == len(bench.objects_in_workspace()) == 3
    assert task.progress(bench) == 0.0
    obj = bench.objects_in_workspace()[0]
    position, _ = bench.scene.pose(obj)
    action = task.oracle(bench, identity)
    outcome = bench.pick(action.x, action.y, action.theta)
    judgement = task.judge(bench, outcome)
    assert judgement.sub_task_success and judgement.progress == pytest.approx(1 / 3) and not judgement.done
    assert outcome.object in bench.removed and len(bench.objects_in_workspace()) == 2
    assert position is not None
    failed = task.judge(bench, bench.pick(0.2, 0.2, 0.0))
    assert not failed.sub_task_success and failed.progress == pytest.approx(1 / 3)


def test_a_narrower_drop_region_lands_the_blocks_inside_a_random_square_of_the_full_region(bench):
    full_low, full_high = (np.asarray(corner) for corner in bench.scene.drop_region)
    task = make_task("clutter-removal", objects=6, drop_region=0.3)
    squares = [task._drop_square(bench) for _ in range(50)]
    sides = np.array([np.subtract(high, low) for low, high in squares])
    assert np.allclose(sides[:, 0], sides[:, 1])  # squares, as the full region is one
    fractions = sides[:, 0] / (full_high - full_low)[0]
    assert fractions.min() >= 0.3 and fractions.max() <= 1.0 and fractions.std() > 0.1
    assert all(np.all(np.asarray(low) >= full_low) and np.all(np.asarray(high) <= full_high) for low, high in squares)
    assert make_task("clutter-removal")._drop_square(bench) is None  # the full region, no draw

    draws = bench.rng.bit_generator.state
    (low, high) = task._drop_square(bench)
    bench.rng.bit_generator.state = draws
    task.reset(bench)  # the same draw, then the drop over it
    centres = np.array([bench.scene.pose(obj)[0][:2] for obj in bench.objects_in_workspace()])
    block_reach = 0.05  # a block that lands on another slides off by at most about its size (m)
    assert np.all(centres >= np.asarray(low) - block_reach) and np.all(centres <= np.asarray(high) + block_reach)
    with pytest.raises(RomannetError, match="drop_region must be in"):
        make_task("clutter-removal", drop_region=0.0)


def test_the_training_drop_region_reaches_training_environments_only():
    config = TaskConfig(name="clutter-removal", train_drop_region=0.5)
    assert config.options() == {"objects": 10}
    assert config.options(training=True) == {"objects": 10, "drop_region": 0.5}
    assert TaskConfig(name="block-stacking", train_drop_region=0.5).options(training=True) == {"goal_height": 4}


def test_stacking_x_and_p_with_progress_reversal(bench):
    task = make_task("block-stacking", goal_height=3, cubes=3)
    bench.reset(0)
    for x in (-0.1, 0.0, 0.1):
        bench.scene.spawn("cube", (x, 0.1, 0.0))
    task._height = bench.stack_height().blocks
    assert task.ideal_actions == 4 and task.progress(bench) == pytest.approx(1 / 3)
    judgement = task.judge(bench, bench.pick(-0.1, 0.1, 0.0))
    assert judgement.sub_task_success and judgement.progress == pytest.approx(1 / 3)
    judgement = task.judge(bench, bench.place(0.0, 0.1, 0.0))
    assert judgement.sub_task_success and judgement.progress == pytest.approx(2 / 3), "the stack rose to 2"
    judgement = task.judge(bench, bench.pick(0.0, 0.1, 0.0))
    assert judgement.sub_task_success and judgement.progress == pytest.approx(1 / 3), "picking off the stack"
    judgement = task.judge(bench, bench.place(-0.15, -0.15, 0.0))
    assert not judgement.sub_task_success, "a place on the table does not raise the stack"
    assert task.judge(bench, bench.pick(-0.15, -0.15, 0.0)).sub_task_success
    judgement = task.judge(bench, bench.place(0.0, 0.1, 0.0))
    assert judgement.sub_task_success and not judgement.done
    assert task.judge(bench, bench.pick(0.1, 0.1, 0.0)).sub_task_success
    judgement = task.judge(bench, bench.place(0.0, 0.1, math.pi / 2))
    assert judgement.done and judgement.progress == 1.0


def test_block_stacking_starts_without_a_stack(bench):
    task = make_task("block-stacking", goal_height=2)
    assert task.reset(bench) == "stack-2"
    assert len(bench.objects_in_workspace()) == 10
    assert bench.stack_height().blocks == 1
    assert all(obj.shape.name == "cube" for obj in bench.scene.objects)


def test_allowed_primitives_follow_the_state(bench):
    stacking, clutter = make_task("block-stacking"), make_task("clutter-removal")
    assert stacking.allowed_primitives(bench) == ("push", "pick")
    bench.scene.spawn("cube", (0.0, 0.0, 0.0))
    assert bench.pick(0.0, 0.0, 0.0).success
    assert stacking.allowed_primitives(bench) == ("place",)
    assert clutter.allowed_primitives(bench) == ()
    assert stacking.step_cap() >= 2 * CONSECUTIVE_FAILURES_CUTOFF


def _solve(task, bench, case=None):
    """Run the oracle to the goal; the primitives it used, or None if it did not get there."""
    task.reset(bench, case)
    used = []
    for _ in range(task.step_cap()):
        action = task.oracle(bench, identity)
        used.append(action.primitive)
        judgement = task.judge(bench, getattr(bench, action.primitive)(action.x, action.y, action.theta))
        if judgement.done:
            return used
    return None


def test_the_oracle_clears_small_clutter(bench):
    assert _solve(make_task("clutter-removal", objects=4), bench)


def test_the_oracle_stacks_three(bench):
    assert _solve(make_task("block-stacking", goal_height=3), bench)


def test_the_oracle_clears_a_packed_arrangement_by_pushing_first(bench):
    used = _solve(make_task("challenging-arrangements"), bench, case="00-two-arches-cylinder")
    assert used is not None and "push" in used and used.count("pick") == 4
