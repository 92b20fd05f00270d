import math

import numpy as np
import pybullet
import pytest
from scipy.spatial import ConvexHull

from romannet.envs import ManipulationEnv
from romannet.errors import RomannetError
from romannet.tasks import make_task
from romannet.tasks.ravens.assembling_kits import KIT_SHAPES, TEST_SHAPES, TRAIN_SHAPES


def inside(kind, points, slack=2e-4):
    """Which of ``points`` (N, 2; m) lie in the shape seen from above (within ``slack`` m of it)."""
    hulls = [ConvexHull(part.corner_points()[:, :2]) for part in kind.shape(0.02).parts]
    return np.any([np.all(points @ h.equations[:, :2].T + h.equations[:, 2] <= slack, axis=1) for h in hulls], axis=0)


def turned(points, angle):
    c, s = math.cos(angle), math.sin(angle)
    return points @ np.array([[c, s], [-s, c]])


def test_20_kinds_about_6_cm_wide_and_2_cm_thick_14_for_training_6_for_test():
    assert len(KIT_SHAPES) == 20 and len(TRAIN_SHAPES) == 14 and len(TEST_SHAPES) == 6
    assert len({kind.name for kind in KIT_SHAPES}) == 20
    for kind in KIT_SHAPES:
        shape = kind.shape(0.02)
        assert 0.044 <= max(shape.size[:2]) <= 0.07 and shape.size[2] == 0.02, kind.name


@pytest.mark.parametrize("kind", [k for k in KIT_SHAPES if k.symmetry < 2 * math.pi], ids=lambda k: k.name)
def test_each_symmetry_turns_the_shape_onto_itself(kind):
    grid = np.stack(np.meshgrid(*[np.linspace(-0.04, 0.04, 81)] * 2), axis=-1).reshape(-1, 2)
    points = grid[inside(kind, grid, slack=-2e-4)]
    assert len(points) > 500
    if kind.symmetry == 0:  # the disc: any turn
        assert inside(kind, turned(points, 0.7)).all()
        return
    assert inside(kind, turned(points, kind.symmetry)).all()
    assert not inside(kind, turned(points, kind.symmetry / 2)).all(), "half the turn does not"


def test_the_mode_picks_the_kinds_through_the_environment(ravens_sim):
    env = ManipulationEnv("assembling-kits", sim=ravens_sim, rotations=18)
    seen = {"train": set(), "test": set()}
    for seed in range(3):
        for mode in seen:
            env.reset(seed=seed, options={"mode": mode})
            seen[mode] |= {kind.name for kind in env.task.kinds}
    assert seen["train"] <= {k.name for k in TRAIN_SHAPES} and seen["test"] <= {k.name for k in TEST_SHAPES}
    env.reset(seed=0)
    assert env.task.mode == "train", "a reset without a mode is a training episode"
    with pytest.raises(RomannetError, match="unknown mode 'val'"):
        env.reset(seed=0, options={"mode": "val"})
    env.close()


def test_a_board_5_drawn_slots_and_5_shapes(bench):
    task = make_task("assembling-kits")
    assert task.reset(bench) == "assembling-kits" and task.progress(bench) == 0.0
    board, *slots = bench.scene.fixtures
    assert board.shape.size[:2] == (0.28, 0.2) and len(slots) == 5 and len(bench.scene.objects) == 5
    assert [s.shape.name for s in slots] == [f"{kind.name}-slot" for kind in task.kinds]
    assert all(not pybullet.getContactPoints(bodyA=s.body, physicsClientId=bench.scene.client) for s in slots)
    assert task.max_steps == 10 and task.ideal_actions == 10


def test_a_shape_counts_on_a_slot_of_its_kind_within_15_degrees_modulo_its_symmetry(bench, episode, teleport):
    for seed in range(20):  # a seed with a shape of some symmetry and two different kinds
        task = episode("assembling-kits", seed)
        kinds = task.kinds
        first = next((i for i, k in enumerate(kinds) if 0 < k.symmetry < 2 * math.pi), None)
        other = next((i for i, k in enumerate(kinds) if first is not None and k.name != kinds[first].name), None)
        if other is not None:
            break
    (goal,) = task.goals
    shape, symmetry = goal.objects[first], kinds[first].symmetry
    slot, elsewhere = goal.targets[first], goal.targets[other]
    teleport(shape, slot.x, slot.y, 0.015, slot.yaw + symmetry)
    assert task.progress(bench) == pytest.approx(1 / 5), "turned by its symmetry, it fits"
    teleport(shape, slot.x, slot.y, 0.015, slot.yaw + symmetry + math.radians(10))
    assert task.progress(bench) == pytest.approx(1 / 5)
    teleport(shape, slot.x + 0.012, slot.y, 0.015, slot.yaw)
    assert task.progress(bench) == 0.0, "1.2 cm off"
    teleport(shape, slot.x, slot.y, 0.015, slot.yaw + math.radians(20))
    assert task.progress(bench) == 0.0, "20 degrees off"
    teleport(shape, elsewhere.x, elsewhere.y, 0.015, elsewhere.yaw)
    assert task.progress(bench) == 0.0, "another kind's slot"


def test_the_oracle_assembles_the_kit(oracle_episode):
    judgements = oracle_episode("assembling-kits", 1)
    assert all(judgement.sub_task_success for judgement in judgements)
    assert judgements[-1].done and judgements[-1].progress == pytest.approx(1.0)
