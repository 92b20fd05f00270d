import json
import subprocess
import sys

import numpy as np
import pytest

from romannet import __version__
from romannet.cli import main


def test_help_and_version(capsys):
    with pytest.raises(SystemExit) as exit_info:
        main(["--version"])
    assert exit_info.value.code == 0
    assert __version__ in capsys.readouterr().out
    with pytest.raises(SystemExit):
        main(["--help"])
    assert "render" in capsys.readouterr().out


def test_console_entry_point_runs():
    result = subprocess.run([sys.executable, "-m", "romannet", "--version"], capture_output=True, text=True)
    assert result.returncode == 0 and "romannet" in result.stdout


def test_render_random_clutter_writes_every_file(tmp_path):
    out = tmp_path / "render"
    assert main(["render", "--objects", "4", "--seed", "2", "--out", str(out)]) == 0
    height = np.load(out / "heightmap.npy")
    assert height.dtype == np.float32 and height.shape == (64, 64) and height.max() > 0.02
    depth = np.load(out / "camera_depth.npy")
    assert depth.shape == (240, 320) and 0.5 < depth.min() < 1.01
    scene = json.loads((out / "scene.json").read_text())
    assert len(scene["objects"]) == 4 and scene["heightmap"]["resolution"] == 0.007
    assert scene["workspace"]["x"] == [-0.224, 0.224]
    assert {"shape", "color", "position", "quaternion_xyzw"} <= set(scene["objects"][0])
    config = json.loads((out / "config.json").read_text())
    assert config["sim"]["camera"]["width"] == 320
    for name in ("color.png", "camera.png"):
        assert (out / name).stat().st_size > 0


def test_render_an_arrangement_case(tmp_path):
    cases = tmp_path / "cases.json"
    cases.write_text(json.dumps({"format": "romannet-arrangements/1", "cases": [
        {"name": "a", "objects": [{"shape": "cube", "position": [0, 0, 0]}]},
        {"name": "b", "objects": [{"shape": "arch", "position": [0.1, 0, 0]},
                                  {"shape": "cube", "position": [-0.1, 0, 0]}]},
    ]}))
    out = tmp_path / "case"
    assert main(["render", "--cases", str(cases), "--case", "b", "--out", str(out)]) == 0
    scene = json.loads((out / "scene.json").read_text())
    assert scene["case"]["name"] == "b"
    assert [o["shape"] for o in scene["objects"]] == ["arch", "cube"]


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--cases", "missing.json"], "arrangement file not found"),
        (["--set", "sim.camera.widht=3"], "unknown config key 'sim.camera.widht'"),
        (["--set", "sim.camera.width=wide"], "sim.camera.width': expected an integer"),
        (["--preset", "gpu"], "unknown preset 'gpu'"),
        (["--case", "x"], "--case needs --cases"),
    ],
)
def test_bad_input_is_one_clear_line(tmp_path, capsys, args, message):
    assert main(["render", "--out", str(tmp_path / "x"), *args]) == 2
    err = capsys.readouterr().err.strip()
    assert message in err and len(err.splitlines()) == 1


def test_every_flag_of_the_table_is_a_flag_of_its_commands_and_sets_a_config_key():
    from romannet.cli import FLAG_KEYS, TASK_FLAG_TASKS, build_parser
    from romannet.config import RunConfig
    from romannet.typed_config import parse_override

    commands = build_parser()._subparsers._group_actions[0].choices
    for name in ("evaluate", "show", "demos", "train", "train-demos"):
        dests = {action.dest for action in commands[name]._actions} | set(commands[name]._defaults)
        for row in ("task", *([name] if name in FLAG_KEYS else [])):
            assert set(FLAG_KEYS[row]) <= dests, (name, row)
    for flags in FLAG_KEYS.values():
        for key in flags.values():
            parse_override(RunConfig, (key, None))  # refuses an unknown key
    assert set(TASK_FLAG_TASKS) <= set(FLAG_KEYS["task"])


def test_render_records_its_provenance_and_refuses_clutter_the_workspace_cannot_hold(tmp_path, capsys):
    out = tmp_path / "render"
    assert main(["render", "--objects", "1", "--out", str(out)]) == 0
    provenance = json.loads((out / "config.json").read_text())["provenance"]
    assert [record["command"] for record in provenance] == [f"romannet render --objects 1 --out {out}"]
    assert provenance[0]["romannet"] == __version__
    assert main(["render", "--objects", "1000", "--out", str(tmp_path / "many")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--objects = 1000: the workspace holds at most 54 dropped blocks" in err[0]
    assert main(["render", "--objects", "60", "--set", "sim.workspace.x=[-0.4, 0.4]", "--set",
                 "sim.workspace.y=[-0.4, 0.4]", "--seed", "-1", "--out", str(tmp_path / "wide")]) == 2
    assert "--seed must be >= 0" in capsys.readouterr().err, "a wider workspace holds 60 (174)"
    run = tmp_path / "run"
    run.mkdir()
    (run / "checkpoints").mkdir()
    (run / "checkpoints" / "latest").write_text("ckpt-00000002\n")
    assert main(["render", "--objects", "1", "--out", str(run)]) == 2
    assert "holds a training run (checkpoints), not a rendered scene" in capsys.readouterr().err


def test_the_machine_record_names_the_first_processors_family_and_model(tmp_path):
    from romannet import provenance

    info = tmp_path / "cpuinfo"
    info.write_text("processor\t: 0\ncpu family\t: 26\nmodel\t\t: 2\nmodel name\t: AMD EPYC\n"
                    "flags\t\t: fpu avx2 avx512_bf16\n\n"
                    "processor\t: 1\ncpu family\t: 25\nmodel\t\t: 1\n")
    fields = provenance.cpuinfo_fields(info)
    assert (fields["model name"], fields["cpu family"], fields["model"]) == ("AMD EPYC", "26", "2")
    assert provenance.BFLOAT16_FLAGS & set(fields["flags"].split())
    assert provenance.cpuinfo_fields(tmp_path / "missing") == {}
    assert set(provenance.machine()) >= {"cpu", "cpu_id", "bfloat16_units", "cores", "torch",
                                         "torch_threads"}


def test_git_commit_is_the_checkouts_or_none_and_never_fails(tmp_path, monkeypatch):
    from romannet import provenance

    commit = provenance.git_commit()
    assert commit is None or len(commit) == 40
    monkeypatch.setattr(provenance, "_PACKAGE", tmp_path)  # not in a checkout
    assert provenance.git_commit() is None
    monkeypatch.setenv("PATH", str(tmp_path))  # no git at all
    assert provenance.git_commit() is None
