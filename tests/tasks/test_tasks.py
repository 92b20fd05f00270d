import math

import pytest

from romannet.errors import RomannetError
from romannet.sim.workbench import Workbench
from romannet.tasks import make_task
from romannet.tasks.base import CONSECUTIVE_FAILURES_CUTOFF, WorldAction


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
