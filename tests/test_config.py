import pytest

from romannet.config import default_preset, load_config
from romannet.errors import RomannetError
from romannet.typed_config import as_dict, override


def test_presets_hold_the_paper_and_cpu_settings():
    paper = load_config("paper")
    assert paper.sim.heightmap.resolution == 0.002
    assert (paper.sim.camera.width, paper.sim.camera.height, paper.sim.camera.fx) == (640, 480, 618.62)
    cpu = load_config("cpu")
    assert cpu.preset == "cpu" and cpu.sim.heightmap.resolution == 0.007


def test_overrides_are_typed_and_checked():
    config = load_config("cpu", ["sim.camera.depth_noise_std=0.001", "sim.gripper='suction'"])
    assert config.sim.camera.depth_noise_std == 0.001 and config.sim.gripper == "suction"
    assert override(config, "sim.camera.position=[0, 0, 1.2]").sim.camera.position == (0.0, 0.0, 1.2)
    with pytest.raises(RomannetError, match="not one of"):
        load_config("cpu", ["sim.gripper=claw"])
    with pytest.raises(RomannetError, match="expected a number"):
        load_config("cpu", ["sim.heightmap.resolution=true"])
    with pytest.raises(RomannetError, match="key=value"):
        load_config("cpu", ["sim.gripper"])


def test_a_preset_file_with_an_unknown_key_is_refused(tmp_path):
    path = tmp_path / "mine.toml"
    path.write_text("[sim.camera]\nwidht = 3\n")
    with pytest.raises(RomannetError, match="unknown config key 'sim.camera.widht'"):
        load_config(str(path))
    path.write_text("[sim.camera\n")
    with pytest.raises(RomannetError, match="not valid TOML"):
        load_config(str(path))


def test_round_trip_through_a_dict():
    config = load_config("paper")
    assert as_dict(config)["sim"]["camera"]["position"] == [0.0, 0.0, 1.0]


def test_a_ravens_task_starts_from_the_ravens_workbench_and_its_presets_override_it():
    full = load_config("ravens")
    assert full.task.name == "place-red-in-green" and full.env.rotations == 36
    assert full.sim.workspace.x == (0.25, 0.75) and full.sim.workspace.y == (-0.5, 0.5)
    assert full.sim.gripper == "suction" and len(full.sim.camera.extra_views) == 2
    assert (full.sim.camera.width, full.sim.camera.fx, full.sim.heightmap.resolution) == (640, 450.0, 0.003125)
    cpu = load_config("ravens-cpu", ["task.name='stack-block-pyramid'", "sim.heightmap.resolution=0.0125"])
    assert cpu.sim.camera.width == 320 and cpu.sim.camera.extra_views == full.sim.camera.extra_views
    assert cpu.sim.heightmap.resolution == 0.0125 and cpu.sim.workspace == full.sim.workspace
    assert load_config("cpu").sim.workspace.x == (-0.224, 0.224), "the paper's tasks keep the paper's workbench"


def test_a_preset_of_the_other_suite_is_refused_and_each_task_has_a_default():
    with pytest.raises(RomannetError, match="preset 'cpu' is not made for task 'place-red-in-green'"):
        load_config("cpu", ["task.name='place-red-in-green'"])
    with pytest.raises(RomannetError, match="preset 'ravens' is not made for task 'block-stacking'"):
        load_config("ravens", ["task.name='block-stacking'"])
    assert default_preset("stack-block-pyramid") == "ravens-cpu" and default_preset("clutter-removal") == "cpu"
    assert default_preset(None) == "cpu"


def test_overrides_are_set_on_the_preset_in_one_pass_and_built_once(monkeypatch):
    from romannet import typed_config
    from romannet.config import RunConfig

    built = []
    real_build = typed_config.build
    monkeypatch.setattr(typed_config, "build", lambda cls, *a: built.append(cls) or real_build(cls, *a))
    config = load_config("cpu", ["sim.camera={width=100}", "sim.camera.fx=50.0", ("learning.iterations", 7),
                                 "task.name='clutter-removal'", "task.objects=3"])
    assert built.count(RunConfig) == 1
    assert (config.sim.camera.width, config.sim.camera.fx, config.sim.camera.height) == (100, 50.0, 480), (
        "a replaced table takes the defaults for the keys it lacks")
    assert (config.learning.iterations, config.task.name, config.task.objects) == (7, "clutter-removal", 3)


def test_a_wrong_value_is_refused_even_when_a_later_override_replaces_it(tmp_path):
    with pytest.raises(RomannetError, match="not one of"):
        load_config("cpu", ["sim.gripper=claw", "sim.gripper='suction'"])
    with pytest.raises(RomannetError, match="actors must be in"):
        load_config("cpu", ["learning.actors=0", "learning.actors=2"])
    path = tmp_path / "mine.toml"
    path.write_text("[sim]\ncamera = 5\n")
    with pytest.raises(RomannetError, match="config sim.camera: expected a table"):
        load_config(str(path), ["sim.camera.width=3"])


@pytest.mark.parametrize(("assignment", "unknown"), [("sim.gripper.x=1", "sim.gripper"), ("sim.foo.bar=1", "sim.foo"),
                                                     ("learning.nope=1", "learning.nope")])
def test_an_override_names_the_unknown_part_of_its_key(assignment, unknown):
    with pytest.raises(RomannetError, match=rf"unknown config key '{unknown}' in override '{assignment}'"):
        load_config("cpu", [assignment])
