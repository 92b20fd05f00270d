import math

import pytest

from romannet.sim.actions import ActionGrid
from romannet.tasks import make_task
from romannet.tasks.ravens.base import planar_pose, yaw_difference
from romannet.tasks.ravens.palletizing_boxes import BOX, BOXES, PALLET_SIZE


def test_a_pallet_at_one_end_and_18_boxes_apart_at_the_other(bench):
    task = make_task("palletizing-boxes")
    ends = set()
    for seed in range(3):
        bench.reset(seed)
        assert task.reset(bench) == "palletizing-boxes" and task.progress(bench) == 0.0
        (pallet,) = bench.scene.fixtures
        boxes = bench.scene.objects
        assert pallet.shape.size[:2] == PALLET_SIZE and len(boxes) == BOXES == 18
        assert all(box.shape.size == pytest.approx((0.09, 0.0567, 0.0567), abs=1e-4) for box in boxes)
        side = math.copysign(1.0, planar_pose(bench, pallet).y)
        ends.add(side)
        centres = [planar_pose(bench, box) for box in boxes]
        assert all(c.y * side < 0.1 and bench.scene.in_workspace(box) for c, box in zip(centres, boxes, strict=True))
        assert min(math.dist((a.x, a.y), (b.x, b.y)) for a in centres for b in centres if a is not b) > 0.107
        assert task.ideal_actions == 36 and task.max_steps == 30
    assert ends == {1.0, -1.0}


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


def test_the_oracle_fills_the_places_in_order_and_finishes_the_stack(bench, episode, teleport):
    task = episode("palletizing-boxes", 2)
    boxes = bench.scene.objects
    for box, (place, z) in zip(boxes[:12], task.places, strict=False):  # the two lower layers, by hand
        teleport(box, place.x, place.y, z, place.yaw)
    bench.scene.settle()
    assert task.oracle_goal(bench).targets == [task.places[12][0]], "the top layer's first place comes next"
    for _ in range(12):
        action = task.oracle(bench, lambda action: action)
        judgement = task.judge(bench, getattr(bench, action.primitive)(action.x, action.y, action.theta))
        assert judgement.sub_task_success
    assert judgement.done and judgement.progress == pytest.approx(1.0)
    assert all(any(task._fills(bench, box, place, z) for box in boxes) for place, z in task.places)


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
    assert len(turns) == 4 and max(turns) <= math.radians(90 + 10)  # 10: half the grid's 20-degree step
