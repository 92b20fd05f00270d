import pytest

from romannet.config import load_config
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
