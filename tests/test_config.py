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
    config = load_config("paper", ["sim.camera.depth_noise_std=0.001", "sim.gripper='suction'"])
    assert config.sim.camera.depth_noise_std == 0.001 and config.sim.gripper == "suction"
    assert override(config, "sim.camera.position=[0, 0, 1.2]").sim.camera.position == (0.0, 0.0, 1.2)
    with pytest.raises(RomannetError, match="not one of"):
        load_config("cpu", ["sim.gripper=claw"])
    with pytest.raises(RomannetError, match="expected a number"):
        load_config("cpu", ["sim.heightmap.resolution=true"])
    with pytest.raises(RomannetError, match="key=value"):
        load_config("cpu", ["sim.gripper"])


def test_the_pick_clearance_is_off_for_a_gripper_without_jaws_and_refused_when_asked_for():
    assert load_config("cpu").learning.pick_clearance, "the CPU preset keeps picks clear"
    assert not load_config("paper").learning.pick_clearance, "the paper preset does not"
    with pytest.raises(RomannetError, match="parallel-jaw gripper, not sim.gripper = 'suction'"):
        load_config("cpu", ["sim.gripper='suction'", "learning.pick_clearance=true"])
    with pytest.raises(RomannetError, match="parallel-jaw gripper, not sim.gripper = 'suction'"):
        load_config("cpu", ["sim.gripper='suction'", ("learning", {"pick_clearance": True})])
    suction = load_config("cpu", ["sim.gripper='suction'"])
    assert suction.sim.gripper == "suction" and not suction.learning.pick_clearance, "the preset's: off"
    assert not load_config("cpu", ["task.name='bin-picking'"]).learning.pick_clearance, "a suction task's workbench"
    with pytest.raises(RomannetError, match="pick_clearance_margin_m must be >= 0"):
        load_config("cpu", ["learning.pick_clearance_margin_m=-0.01"])


def test_a_suction_tip_wider_than_the_cup_is_refused():
    assert load_config("ravens-cpu", ["sim.suction_tip_radius=0.001"]).sim.suction_tip_radius == 0.001
    with pytest.raises(RomannetError, match=r"sim.suction_tip_radius = 0.02: .* at most the cup's 0.012 m"):
        load_config("ravens-cpu", ["sim.suction_tip_radius=0.02"])


def test_the_workspace_colour_is_the_workbench_s_and_checked():
    assert load_config("ravens-cpu", []).sim.workspace.color == (0.2, 0.2, 0.2), "Ravens's dark grey"
    assert load_config("cpu", []).sim.workspace.color == (0.55, 0.55, 0.57)
    with pytest.raises(RomannetError, match=r"sim.workspace.color = \[2.0, 0.0, 0.0\]: three channels"):
        load_config("cpu", ["sim.workspace.color=[2,0,0]"])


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
    # the demonstration learners' CPU settings (the preset's comments point to the probes that chose them)
    learners = [(c.imitation.train_rotations, c.imitation.place_condition, c.transporter.channels) for c in (cpu, full)]
    assert learners == [(4, "pick-cell", 32), (0, "pick-map", 64)]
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


@pytest.mark.parametrize(
    ("assignment", "message"),
    [
        ("learning.seed=-5", "config learning: seed must be >= 0, got -5"),
        ("learning.gamma=1.5", "config learning: gamma must be in [0.0, 1.0], got 1.5"),
        ("learning.learning_rate=0", "config learning: learning_rate must be > 0.0"),
        ("learning.lae_beta=1.0", "config learning: lae_beta must be in [0.0, 1.0)"),
        ("learning.replay_capacity=0", "config learning: replay_capacity must be >= 1"),
        ("learning.loss_alpha=nan", "config learning: loss_alpha must be a number"),
        ("model.channels=0", "config model: channels must be >= 1, got 0"),
        ("model.dropout=1.0", "config model: dropout must be in [0.0, 1.0)"),
        ("imitation.seed=-1", "config imitation: seed must be >= 0"),
        ("imitation.learning_rate=-0.1", "config imitation: learning_rate must be > 0.0"),
        ("imitation.place_crop_px=32", "config imitation: place_crop_px must be odd"),
        ("imitation.place_features=0", "config imitation: place_features must be >= 1"),
        ("env.rotations=0", "config env: rotations must be >= 1"),
        ("task.objects=0", "config task: objects must be >= 1"),
        ("task.goal_height=9", "config task: goal_height must be in [2, 5], got 9"),
        ("task.train_drop_region=0", "config task: train_drop_region must be in [0.1, 1.0], got 0"),
        ("sim.camera.width=0", "config sim.camera: width must be >= 1"),
        ("sim.camera.far=0.05", "config sim.camera: far must be > 0.1"),
        ("sim.camera.depth_noise_std=-0.001", "config sim.camera: depth_noise_std must be >= 0.0"),
        ("sim.heightmap.resolution=0", "config sim.heightmap: resolution must be > 0.0"),
        ("sim.physics.timestep=inf", "config sim.physics: timestep must be > 0.0, got inf"),
        ("sim.physics.max_settle_steps=0", "config sim.physics: max_settle_steps must be >= 1"),
    ],
)
def test_every_numeric_setting_is_range_checked_in_one_line_naming_its_section(assignment, message):
    with pytest.raises(RomannetError) as refused:
        load_config("cpu", [assignment])
    assert message in str(refused.value) and len(str(refused.value).splitlines()) == 1


def test_clutter_is_capped_at_what_the_workspace_holds():
    from romannet.sim.config import RAVENS_WORKBENCH, WorkspaceConfig
    from romannet.sim.workbench import clutter_capacity

    assert clutter_capacity(WorkspaceConfig()) == 54, "0.448 m squared over the shapes' mean largest face"
    assert clutter_capacity(RAVENS_WORKBENCH.workspace) == 136
    clutter = ["task.name='clutter-removal'"]
    assert load_config("cpu", [*clutter, "task.objects=54"]).task.objects == 54
    with pytest.raises(RomannetError, match=r"task.objects \(--objects\) = 1000: the workspace holds at most 54"):
        load_config("cpu", [*clutter, "task.objects=1000"])
    assert load_config("cpu", ["task.objects=1000"]).task.objects == 1000, "only clutter removal drops them"


def test_a_saved_config_json_is_read_back_without_its_provenance(tmp_path):
    from romannet.config import RunConfig
    from romannet.typed_config import save_json, saved_provenance

    path = tmp_path / "config.json"
    config = load_config("cpu", ["model.channels=4"])
    records = [{"romannet": "0.1.0", "command": "romannet train", "date": "2026-01-01T00:00:00+00:00"}]
    save_json(config, path, records)
    assert saved_provenance(path) == records
    assert load_config(str(path)) == config
    assert "provenance" not in as_dict(RunConfig()), "no configuration key"


def test_an_initial_q_needs_the_zero_head():
    assert load_config("cpu", ["model.initial_q=0.5"]).model.initial_q == 0.5
    with pytest.raises(RomannetError, match="initial_q needs head_init = 'zero'"):
        load_config("paper", ["model.initial_q=0.5"])
