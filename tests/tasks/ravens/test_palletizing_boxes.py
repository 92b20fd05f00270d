import math

import pytest

from romannet.sim.actions import ActionGrid
from romannet.tasks import make_task
from romannet.tasks.ravens.base import planar_pose, yaw_difference
from romannet.tasks.ravens.palletizing_boxes import BOX, BOXES, PALLET_SIZE


def test_a_fixed_pallet_one_box_at_the_supply_and_the_others_waiting_beyond_the_map(bench):
    task = make_task("palletizing-boxes")
    yaws = set()
    for seed in range(3):
        bench.reset(seed)
        assert task.reset(bench) == "palletizing-boxes" and task.progress(bench) == 0.0
        (pallet,) = bench.scene.fixtures
        boxes = bench.scene.objects
        assert pallet.shape.size[:2] == PALLET_SIZE and len(boxes) == BOXES == 18
        assert all(box.shape.size == pytest.approx((0.09, 0.0567, 0.0567), abs=1e-4) for box in boxes)
        where = planar_pose(bench, pallet)
        assert (where.x, where.y, where.yaw) == pytest.approx((0.5, 0.25, 0.0)), "Ravens's pallet"
        (come,) = [box for box in boxes if bench.scene.in_workspace(box)]
        supply = planar_pose(bench, come)
        assert (supply.x, supply.y) == pytest.approx((0.5, -0.25), abs=2e-3)
        yaws.add(round(supply.yaw, 3))
        waiting = [bench.scene.pose(box)[0] for box in boxes if box is not come]
        assert all(p[0] > 0.75 + BOX.size[0] / 2 and p[2] == pytest.approx(BOX.size[2] / 2, abs=1e-3) for p in waiting)
        assert bench.observe().height.max() < BOX.size[2] + 0.005, "the waiting boxes are not in the map"
        assert task.ideal_actions == 36 and task.max_steps == 30
    assert len(yaws) == 3, "each box comes at a random yaw"


def test_the_next_box_comes_only_once_the_supply_half_is_empty(bench, episode):
    task = episode("palletizing-boxes", 1)
    grid = ActionGrid(18, bench.grid)
    def on_table():  # the boxes come so far: over the workspace, or held
        return [box for box in bench.scene.objects if bench.scene.in_workspace(box) or box is bench.held_object()]

    (first,) = on_table()
    pick = task.oracle(bench, grid.snap)
    task.judge(bench, bench.pick(pick.x, pick.y, pick.theta))
    assert on_table() == [first], "nothing comes while a box is held"
    task.judge(bench, bench.place(0.6, -0.3, pick.theta))
    assert on_table() == [first], "put back on the supply's half: nothing new"
    for _ in range(2):
        action = task.oracle(bench, grid.snap)
        task.judge(bench, getattr(bench, action.primitive)(action.x, action.y, action.theta))
    assert len(on_table()) == 2 and planar_pose(bench, first).y > 0, "on the pallet, and the next one came"


def test_the_stack_has_three_layers_of_six_each_turned_a_quarter_turn(bench):
    task = make_task("palletizing-boxes")
    task.reset(bench)
    heights = sorted({round(z, 4) for _, z in task.places})
    assert len(task.places) == 18 and len(heights) == 3
    assert heights[1] - heights[0] == pytest.approx(BOX.size[2], abs=1e-4)
    layers = [[place for place, z in task.places if round(z, 4) == h] for h in heights]
    assert [len(layer) for layer in layers] == [6, 6, 6]
    assert yaw_difference(layers[0][0].yaw, layers[1][0].yaw, math.pi) == pytest.approx(math.pi / 2)
    assert [c for p in layers[0] for c in (p.x, p.y)] == pytest.approx([c for p in layers[2] for c in (p.x, p.y)])


def test_credit_is_the_fraction_of_the_boxes_over_the_pallet(bench, episode, teleport):
    task = episode("palletizing-boxes", 0)
    boxes = bench.scene.objects
    for box, (place, z) in zip(boxes[:9], task.places, strict=False):
        teleport(box, place.x, place.y, z, place.yaw)
    assert task.progress(bench) == pytest.approx(9 / 18)
    pallet = planar_pose(bench, bench.scene.fixtures[0])
    edge = pallet.compose(PALLET_SIZE[0] / 2, 0.0)  # a box centred on the pallet's edge, across it: half over it
    teleport(boxes[9], edge.x, edge.y, 0.1, pallet.yaw)
    assert task.progress(bench) == pytest.approx(9.5 / 18)


def test_the_oracle_stacks_all_18_boxes_as_they_come(oracle_episode):
    judgements = oracle_episode("palletizing-boxes", 2)
    assert len(judgements) == 36 and all(judgement.sub_task_success for judgement in judgements)
    assert judgements[-1].done and judgements[-1].progress == pytest.approx(1.0)


def test_the_oracle_turns_a_box_the_lesser_way_round_on_the_action_grid(bench, episode):
    task = episode("palletizing-boxes", 4)
    grid = ActionGrid(18, bench.grid)
    turns = []
    for _ in range(8):  # 4 boxes; of a box's two half turns onto its place, the oracle takes the lesser
        action = task.oracle(bench, grid.snap)
        if action.primitive == "pick":
            pick_theta = action.theta
        else:
            turns.append(abs(math.remainder(action.theta - pick_theta, 2 * math.pi)))
        task.judge(bench, getattr(bench, action.primitive)(action.x, action.y, action.theta))
    assert len(turns) == 4 and max(turns) <= math.radians(90 + 10) + 1e-9  # 10: half the grid's 20-degree step
