"""The 11 challenging arrangements (after VPG) shipped as ``romannet/data/challenging_arrangements.json``.

Each case is a tightly packed group plus one isolated object; these tests load the file, settle every case in
simulation (CPU preset) and check the layout rules the cases were designed to: counts, stability, one isolated
object at least 0.10 m from everything, and one connected group whose members touch (bounding-box gaps <= 3 mm).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from importlib import resources

import numpy as np
import pybullet
import pytest

from romannet.config import load_config
from romannet.sim.arrangements import ArrangementCase, PlacedObject, load_arrangements
from romannet.sim.shapes import PALETTE
from romannet.sim.workbench import Workbench

#: Case names in order and their object counts (isolated object included), from VPG's challenging arrangements.
EXPECTED_COUNTS = {
    "00-two-arches-cylinder": 4,
    "01-four-arches-row": 5,
    "02-two-triangles-square": 3,
    "03-house": 5,
    "04-split-rectangle-pairs": 5,
    "05-triangle-arch-cylinder": 6,
    "06-two-triangles-side-by-side": 3,
    "07-rectangles-around-cube": 6,
    "08-arches-triangles-row": 6,
    "09-house-cylinder-on-top": 5,
    "10-two-triangles-central-rectangle": 4,
}
NAMES = list(EXPECTED_COUNTS)

LIMIT = 0.17  # m: every object lies inside |x|, |y| <= LIMIT
DRIFT_XY = 0.003  # m: largest allowed x, y drift of an object while the scene settles
DRIFT_DEG = 2.0  # degrees: largest allowed yaw (and tilt) change while the scene settles
ISOLATION = 0.10  # m: the isolated object's least bounding-box distance to every other object
CONTACT = 0.003  # m: largest bounding-box gap between a group member and its nearest group neighbour


@dataclass(frozen=True)
class Settled:
    """One object of a case after ``load_case``: its design, settled pose and axis-aligned bounds."""

    design: PlacedObject
    position: np.ndarray
    quaternion: np.ndarray
    low: np.ndarray
    high: np.ndarray


def _load_shipped() -> list[ArrangementCase]:
    resource = resources.files("romannet") / "data" / "challenging_arrangements.json"
    with resources.as_file(resource) as path:
        return load_arrangements(path)


def _rotation(quaternion) -> np.ndarray:
    return np.array(pybullet.getMatrixFromQuaternion(tuple(quaternion))).reshape(3, 3)


def _box_distance(a: Settled, b: Settled) -> float:
    """Euclidean distance between two axis-aligned boxes (0 where they overlap)."""
    gaps = np.maximum(0.0, np.maximum(a.low - b.high, b.low - a.high))
    return float(np.linalg.norm(gaps))


@pytest.fixture(scope="module")
def cases() -> dict[str, ArrangementCase]:
    return {case.name: case for case in _load_shipped()}


@pytest.fixture(scope="module")
def bench():
    with Workbench(load_config("cpu").sim, seed=0) as workbench:
        yield workbench


@pytest.fixture(scope="module")
def settled(cases, bench) -> dict[str, list[Settled]]:
    """Every case loaded (and so settled) once in the CPU preset's workbench."""
    result = {}
    for name, case in cases.items():
        bench.reset(0)
        spawned = bench.load_case(case)
        objects = []
        for design, obj in zip(case.objects, spawned, strict=True):
            position, quaternion = bench.scene.pose(obj)
            low, high = bench.scene.bounds(obj)
            objects.append(Settled(design, position, quaternion, low, high))
        result[name] = objects
    return result


def _isolated_and_group(objects: list[Settled]) -> tuple[list[int], list[int]]:
    nearest = [
        min(_box_distance(objects[i], objects[j]) for j in range(len(objects)) if j != i) for i in range(len(objects))
    ]
    isolated = [i for i, distance in enumerate(nearest) if distance >= ISOLATION]
    return isolated, [i for i in range(len(objects)) if i not in isolated]


def test_the_file_ships_with_the_package_and_has_the_eleven_cases_in_order(cases):
    assert list(cases) == NAMES
    for name, case in cases.items():
        assert len(case.objects) == EXPECTED_COUNTS[name], name
        assert case.description.strip(), f"{name}: no description"
        assert case.description.count(". ") == 0 and case.description.endswith("."), f"{name}: one sentence"


def test_colours_come_from_the_palette_and_differ_within_a_case(cases):
    palette = {tuple(colour) for colour in PALETTE}
    for name, case in cases.items():
        colours = [obj.color for obj in case.objects]
        assert all(colour in palette for colour in colours), name
        assert len(set(colours)) == len(colours), f"{name}: a colour is used twice"


def test_stacked_objects_rest_exactly_on_what_is_below(cases):
    """A designed z > 0 is the height of the top of an object underneath whose footprint it overlaps."""
    with Workbench(load_config("cpu").sim, seed=0) as workbench:
        for name, case in cases.items():
            workbench.reset(0)
            spawned = [
                workbench.scene.spawn(obj.shape, obj.position, tuple(np.radians(obj.rpy_deg)), obj.color)
                for obj in case.objects
            ]  # not settled: the designed poses
            bounds = [workbench.scene.bounds(obj) for obj in spawned]
            for k, obj in enumerate(case.objects):
                if obj.position[2] == 0:
                    continue
                low, high = bounds[k]
                supports = [
                    j
                    for j, (other_low, other_high) in enumerate(bounds)
                    if j != k
                    and abs(other_high[2] - obj.position[2]) < 1e-6
                    and min(high[0], other_high[0]) - max(low[0], other_low[0]) > 0.01
                    and min(high[1], other_high[1]) - max(low[1], other_low[1]) > 0.01
                ]
                assert supports, f"{name}, object {k}: z = {obj.position[2]} is not the top of anything below"


@pytest.mark.parametrize("name", NAMES)
def test_every_object_stays_where_it_was_designed_after_settling(settled, name):
    for k, obj in enumerate(settled[name]):
        where = f"{name}, object {k} ({obj.design.shape})"
        drift = np.hypot(obj.position[0] - obj.design.position[0], obj.position[1] - obj.design.position[1])
        assert drift <= DRIFT_XY, f"{where}: drifted {drift * 1000:.2f} mm"
        assert abs(obj.low[2] - obj.design.position[2]) <= DRIFT_XY, f"{where}: its bottom moved to z {obj.low[2]}"
        designed = _rotation(pybullet.getQuaternionFromEuler(tuple(np.radians(obj.design.rpy_deg))))
        relative = _rotation(obj.quaternion) @ designed.T
        yaw = math.degrees(math.atan2(relative[1, 0], relative[0, 0]))
        tilt = math.degrees(math.acos(float(np.clip(relative[2, 2], -1.0, 1.0))))
        assert abs(yaw) <= DRIFT_DEG, f"{where}: turned {yaw:.2f} degrees"
        assert tilt <= DRIFT_DEG, f"{where}: tilted {tilt:.2f} degrees"


@pytest.mark.parametrize("name", NAMES)
def test_everything_lies_well_inside_the_workspace(settled, name):
    for k, obj in enumerate(settled[name]):
        reach = max(abs(obj.low[0]), abs(obj.high[0]), abs(obj.low[1]), abs(obj.high[1]))
        assert reach <= LIMIT, f"{name}, object {k}: reaches {reach:.4f} m from the centre"


@pytest.mark.parametrize("name", NAMES)
def test_one_isolated_object_and_one_tightly_packed_group(settled, name):
    objects = settled[name]
    isolated, group = _isolated_and_group(objects)
    assert len(isolated) == 1, f"{name}: objects at least {ISOLATION} m from all others: {isolated}"
    assert 2 <= len(group) <= 6, name
    # every member touches another (gap <= 3 mm), and the touching relation connects the whole group
    reached, frontier = {group[0]}, [group[0]]
    while frontier:
        i = frontier.pop()
        for j in group:
            if j not in reached and _box_distance(objects[i], objects[j]) <= CONTACT:
                reached.add(j)
                frontier.append(j)
    assert reached == set(group), f"{name}: objects {sorted(set(group) - reached)} are apart from the group"


@pytest.mark.parametrize("name", NAMES)
def test_the_isolated_object_can_be_picked(cases, settled, bench, name):
    """The sanity check of each case: the isolated object alone is an easy grasp."""
    (index,) = _isolated_and_group(settled[name])[0]
    bench.reset(0)
    spawned = bench.load_case(cases[name])
    position, _ = bench.scene.pose(spawned[index])
    outcome = bench.pick(float(position[0]), float(position[1]), 0.0)
    assert outcome.success and outcome.object is spawned[index], f"{name}: {outcome.detail}"
