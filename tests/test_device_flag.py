"""--device on the commands that run networks: refused in one line where the device is not here, recorded (asked
and used) in config.json, never inherited from a run's config.json."""

import json

import pytest

from romannet.cli import build_parser, main

TINY = ["--set", "model.channels=4", "--set", "env.rotations=4", "--set", "learning.checkpoint_every=2"]
STACK = ["--task", "block-stacking", "--goal-height", "2"]



def _device_records(folder):
    return [record.get("device") for record in json.loads((folder / "config.json").read_text())["provenance"]]


@pytest.mark.parametrize("command", [
    ["train", *STACK, "--out", "{out}"],
    ["train-demos", "--task", "place-red-in-green", "--data", "{out}-demos", "--out", "{out}"],
    ["evaluate", *STACK, "--policy", "random", "--runs", "1", "--out", "{out}"],
    ["show", *STACK, "--policy", "random", "--out", "{out}/e.gif"],
])
def test_an_unavailable_device_is_refused_in_one_line_before_any_work(no_cuda, tmp_path, capsys, command):
    out = tmp_path / "out"
    args = [arg.replace("{out}", str(out)) for arg in command]
    assert main([*args, "--device", "cuda"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == [err[0]] and err[0].startswith("romannet: error: --device cuda: CUDA is not available")
    assert not (out / "config.json").exists() and not (out / "e.gif").exists()
    assert main([*args, "--device", "gpu"]) == 2
    assert "--device must be auto (CUDA if available, else the CPU), cpu, cuda" in capsys.readouterr().err


def test_every_command_that_runs_networks_documents_device():
    parser = build_parser()
    commands = parser._subparsers._group_actions[0].choices
    for name in ("train", "train-demos", "evaluate", "show"):
        assert "--device" in commands[name].format_help(), name
    for name in ("render", "demos"):
        assert "--device" not in commands[name].format_help(), name


def test_config_json_records_the_device_asked_for_and_used_and_no_run_hands_it_on(no_cuda, tmp_path):
    run = tmp_path / "run"
    assert main(["train", *STACK, "--iterations", "2", "--out", str(run), "--device", "cpu", *TINY]) == 0
    assert _device_records(run) == [{"asked": "cpu", "used": "cpu"}]
    assert "device" not in json.loads((run / "config.json").read_text())["model"]
    # as a run trained on a GPU says it was: its evaluation on this machine takes its own device
    saved = json.loads((run / "config.json").read_text())
    saved["provenance"][0]["device"] = {"asked": "cuda", "used": "cuda:0 (a GPU)"}
    (run / "config.json").write_text(json.dumps(saved))
    evaluation = tmp_path / "ev"
    assert main(["evaluate", *STACK, "--policy", str(run), "--runs", "1", "--out", str(evaluation), "--json"]) == 0
    assert _device_records(evaluation) == [{"asked": "auto", "used": "cpu"}]
    assert main(["train", *STACK, "--iterations", "3", "--out", str(run), "--resume"]) == 0
    assert _device_records(run)[-1] == {"asked": "auto", "used": "cpu"}, "a resume takes its own device too"


@pytest.mark.cuda
def test_a_run_trained_on_a_gpu_resumes_and_is_evaluated_on_the_cpu_and_the_other_way_round(tmp_path):
    gpu_run, cpu_run = tmp_path / "gpu-run", tmp_path / "cpu-run"
    assert main(["train", *STACK, "--iterations", "2", "--out", str(gpu_run), "--device", "cuda", *TINY]) == 0
    assert _device_records(gpu_run)[0]["used"].startswith("cuda:")
    assert main(["train", *STACK, "--iterations", "3", "--out", str(gpu_run), "--resume", "--device", "cpu"]) == 0
    assert main(["evaluate", *STACK, "--policy", str(gpu_run), "--runs", "1", "--out", str(tmp_path / "ev-cpu"),
                 "--device", "cpu"]) == 0
    assert main(["train", *STACK, "--iterations", "2", "--out", str(cpu_run), "--device", "cpu", *TINY]) == 0
    assert main(["evaluate", *STACK, "--policy", str(cpu_run), "--runs", "1", "--out", str(tmp_path / "ev-gpu"),
                 "--device", "cuda"]) == 0
    assert _device_records(tmp_path / "ev-gpu")[0]["used"].startswith("cuda:")
