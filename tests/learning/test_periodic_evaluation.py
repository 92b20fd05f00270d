import json

from tensorboard.backend.event_processing.event_accumulator import EventAccumulator
from tensorboard.plugins.hparams import plugin_data_pb2

from romannet.cli import main
from romannet.evaluation.harness import PERIODIC_SEED_BASE

TINY = ["--set", "model.channels=4", "--set", "env.rotations=4", "--set", "learning.checkpoint_every=2"]


def train(out, *extra):
    return main(["train", "--task", "block-stacking", "--goal-height", "2", "--iterations", "2", "--out", str(out),
                 *TINY, *extra])


def events(out) -> EventAccumulator:
    accumulator = EventAccumulator(str(out / "tensorboard"))
    accumulator.Reload()
    return accumulator


def test_periodic_evaluation_logs_metrics_and_leaves_training_as_it_was(tmp_path):
    assert train(tmp_path / "plain") == 0
    assert train(tmp_path / "evaluated", "--eval-every", "1", "--eval-runs", "1") == 0
    plain, evaluated = ((tmp_path / name / "log.jsonl").read_text() for name in ("plain", "evaluated"))
    assert plain == evaluated
    rows = [json.loads(line) for line in (tmp_path / "evaluated" / "evaluations.jsonl").read_text().splitlines()]
    assert [row["iteration"] for row in rows] == [1, 2]
    assert set(rows[0]) == {"iteration", "completion_rate", "pick_success_rate", "action_efficiency"}
    assert not (tmp_path / "plain" / "evaluations.jsonl").exists()
    accumulator = events(tmp_path / "evaluated")
    scalars = accumulator.Tags()["scalars"]
    assert {"eval/completion_rate", "eval/pick_success_rate", "eval/action_efficiency"} <= set(scalars)
    content = accumulator.PluginTagToContent("hparams")["_hparams_/session_start_info"]
    hparams = plugin_data_pb2.HParamsPluginData.FromString(content).session_start_info.hparams
    assert hparams["learning.method"].string_value == "pac-romannet"
    assert hparams["model.channels"].number_value == 4 and hparams["learning.tpg.sigma_y_m"].number_value > 0
    config = json.loads((tmp_path / "evaluated" / "config.json").read_text())
    assert "eval_every" not in json.dumps(config["learning"])


def test_a_resumed_run_drops_the_evaluations_past_its_checkpoint(tmp_path):
    out = tmp_path / "run"
    assert train(out, "--eval-every", "2", "--eval-runs", "1") == 0
    evaluations = out / "evaluations.jsonl"
    with evaluations.open("a") as handle:
        handle.write(json.dumps({"iteration": 4, "stale": True}) + "\n")  # past the checkpoint at 2
    assert main(["train", "--task", "block-stacking", "--iterations", "4", "--out", str(out), "--resume",
                 "--eval-every", "2", "--eval-runs", "1"]) == 0
    rows = [json.loads(line) for line in evaluations.read_text().splitlines()]
    assert [row["iteration"] for row in rows] == [2, 4] and not any("stale" in row for row in rows)


def test_eval_runs_needs_eval_every_and_the_seeds_are_apart(tmp_path, capsys):
    assert train(tmp_path / "r", "--eval-runs", "2") == 2
    assert capsys.readouterr().err.strip() == "romannet: error: --eval-runs needs --eval-every N"
    assert train(tmp_path / "r", "--eval-every", "0") == 2
    assert "--eval-every must be >= 1" in capsys.readouterr().err
    assert PERIODIC_SEED_BASE == 2_000_000_000
