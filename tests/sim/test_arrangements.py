import json

import numpy as np
import pytest

from romannet.errors import RomannetError
from romannet.sim.arrangements import find_case, load_arrangements, parse_arrangements
from romannet.sim.workbench import Workbench


def _file(tmp_path, cases, fmt="romannet-arrangements/1"):
    path = tmp_path / "cases.json"
    path.write_text(json.dumps({"format": fmt, "cases": cases}))
    return path


def _case(objects, name="c0"):
    return {"name": name, "description": "test", "objects": objects}


def test_a_valid_file_loads_with_defaults(tmp_path):
    path = _file(tmp_path, [_case([{"shape": "arch", "position": [0.02, -0.05, 0.0], "rpy_deg": [0, 0, 90],
                                    "color": [0.9, 0.3, 0.2]}, {"shape": "cube", "position": [0, 0, 0]}])])
    (case,) = load_arrangements(path)
    assert case.name == "c0" and len(case.objects) == 2
    assert case.objects[0].rpy_deg == (0, 0, 90) and case.objects[0].color == (0.9, 0.3, 0.2)
    assert case.objects[1].rpy_deg == (0, 0, 0)
    assert find_case([case], "c0") is case


@pytest.mark.parametrize(
    ("objects", "message"),
    [
        ([{"shape": "archh", "position": [0, 0, 0]}], r"case 'c0', object 0: unknown shape 'archh'"),
        ([{"shape": "cube", "position": [0, 0, 0]}, {"shape": "cube", "position": [0.3, 0, 0]}],
         r"case 'c0', object 1: position \(0.3, 0.0\) is outside the workspace"),
        ([{"shape": "cube"}], r"case 'c0', object 0: missing key 'position'"),
        ([{"position": [0, 0, 0]}], r"case 'c0', object 0: missing key 'shape'"),
        ([{"shape": "cube", "position": [0, 0]}], r"object 0: 'position' must be a list of 3 numbers"),
        ([{"shape": "cube", "position": [0, 0, -0.1]}], r"object 0: position z -0.1 is below the table"),
        ([{"shape": "cube", "position": [0, 0, 0], "colour": [1, 0, 0]}], r"object 0: unknown key 'colour'"),
        ([{"shape": "cube", "position": [0, 0, 0], "color": [2, 0, 0]}], r"object 0: 'color' values"),
        ([], r"case 'c0': missing key 'objects'"),
    ],
)
def test_refusals_name_the_case_the_object_and_the_problem(tmp_path, objects, message):
    with pytest.raises(RomannetError, match=message):
        load_arrangements(_file(tmp_path, [_case(objects)]))


def test_refusals_of_the_file_itself(tmp_path):
    with pytest.raises(RomannetError, match="not found"):
        load_arrangements(tmp_path / "missing.json")
    bad = tmp_path / "bad.json"
    bad.write_text("{not json")
    with pytest.raises(RomannetError, match="not valid JSON"):
        load_arrangements(bad)
    with pytest.raises(RomannetError, match="'format' must be"):
        load_arrangements(_file(tmp_path, [_case([{"shape": "cube", "position": [0, 0, 0]}])], fmt="other/2"))
    with pytest.raises(RomannetError, match="missing key 'name'"):
        parse_arrangements({"format": "romannet-arrangements/1", "cases": [{"objects": []}]})
    cube = [{"shape": "cube", "position": [0, 0, 0]}]
    with pytest.raises(RomannetError, match="case 'c0' appears more than once"):
        parse_arrangements({"format": "romannet-arrangements/1", "cases": [_case(cube), _case(cube)]})
    with pytest.raises(RomannetError, match="no case 'x'"):
        find_case(parse_arrangements({"format": "romannet-arrangements/1", "cases": [_case(cube)]}), "x")


def test_positions_give_the_lowest_point_and_rotations_apply(tmp_path, cpu_sim):
    path = _file(tmp_path, [_case([
        {"shape": "triangle", "position": [-0.1, 0.1, 0.0], "rpy_deg": [0, 0, 90]},
        {"shape": "long-block", "position": [0.1, -0.1, 0.0], "rpy_deg": [90, 0, 0]},
        {"shape": "cube", "position": [0.1, 0.1, 0.0]},
    ])])
    (case,) = load_arrangements(path)
    with Workbench(cpu_sim) as bench:
        triangle, block, cube = bench.load_case(case)
        for obj in (triangle, block, cube):
            low, _ = bench.scene.bounds(obj)
            assert low[2] == pytest.approx(0.0, abs=2e-3)
        low, high = bench.scene.bounds(triangle)  # yaw 90: the 0.093 base now runs along y
        assert high[1] - low[1] == pytest.approx(0.093, abs=2e-3)
        low, high = bench.scene.bounds(block)  # roll 90: the long block lies down along y
        assert high[2] - low[2] == pytest.approx(0.05, abs=2e-3)
        assert high[1] - low[1] == pytest.approx(0.10, abs=2e-3)
        position, _ = bench.scene.pose(cube)
        assert np.allclose(position[:2], (0.1, 0.1), atol=1e-3)
