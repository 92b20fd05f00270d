import json

import numpy as np
import pytest

from romannet.evaluation.policies import TransporterPolicy, load_run_policy
from romannet.learning.config import ImitationConfig, TransporterConfig
from romannet.learning.runs import LOG_NAME
from romannet.learning.transporter import TransporterTrainer
from romannet.sim.actions import PixelAction
from romannet.typed_config import as_dict
from tests.learning.test_imitation import kind_of, make_demos, pick_then_place

NETS = TransporterConfig(channels=4, crop_px=5)


def test_training_lowers_the_loss_and_the_policy_then_solves_the_demonstration(synthetic, tmp_path):
    demos = make_demos(synthetic, tmp_path / "d", 1)
    # unaugmented: the synthetic task's turn differs from seed to seed, so only this seed's pixels can be learned
    config = ImitationConfig(demos=1, iterations=60, learning_rate=0.003, checkpoint_every=100, rotate=False,
                             shift_px=0, learner="transporter")
    trainer = TransporterTrainer(demos, NETS, config, tmp_path / "run", "pick-place")
    trainer.run(60)
    rows = [json.loads(line) for line in (tmp_path / "run" / LOG_NAME).read_text().splitlines()]
    assert set(rows[0]) == {"iteration", "samples", "pick_loss", "place_loss", "loss"}
    losses = [row["loss"] for row in rows]
    assert len(losses) == 60 and np.mean(losses[-5:]) < 0.5 * np.mean(losses[:5])
    make_env, _ = synthetic
    env = make_env()
    policy = TransporterPolicy(NETS, config, "pick-place", 4, trainer.model.state_dict())
    pick, place = pick_then_place(policy, env)
    # the pick at yaw 0; the place at its rotation relative to the pick's (seed 0: 0, and the one-cell block looks
    # the same at every quarter turn, so the rotations tie and the first is taken)
    assert pick == PixelAction("pick", 0, *env.block) and place == PixelAction("place", env.turn, *env.target)
    assert env.step(place)[2], "the one demonstration, reproduced"


@pytest.mark.parametrize("env", ["synthetic", "synthetic_push"])
def test_a_run_folder_loads_as_a_transporter_policy(env, request, tmp_path):
    synthetic = request.getfixturevalue(env)
    demos, kind = make_demos(synthetic, tmp_path / "d", 1), kind_of(synthetic)
    config = ImitationConfig(demos=1, iterations=2, learner="transporter")
    TransporterTrainer(demos, NETS, config, tmp_path / "run", kind).run(2)
    saved = {"learner": "demonstrations", "imitation": as_dict(config), "transporter": as_dict(NETS)}
    (tmp_path / "run" / "config.json").write_text(json.dumps(saved))
    env = synthetic[0]()
    policy = load_run_policy(tmp_path / "run", env)
    assert isinstance(policy, TransporterPolicy) and policy.kind == kind
    policy.reset(0)
    observation, info = env.reset(seed=0)
    action = policy.act(observation, info)
    assert env.action_space.contains(action.to_array())


@pytest.mark.parametrize("learner", ["pac-romannet", "transporter"])
def test_the_checkpoints_of_keep_at_are_kept_beside_the_latest(synthetic, learner, tmp_path):
    from romannet.learning.imitation import ImitationTrainer
    from tests.learning.test_imitation import MODEL

    demos = make_demos(synthetic, tmp_path / "d", 1)
    config = ImitationConfig(demos=1, iterations=7, checkpoint_every=2, keep_at=(1, 3), learner=learner)
    trainer = (TransporterTrainer(demos, NETS, config, tmp_path / "run", "pick-place") if learner == "transporter"
               else ImitationTrainer(demos, MODEL, config, tmp_path / "run", "pick-place"))
    trainer.run(7)
    kept = sorted(p.name for p in (tmp_path / "run" / "checkpoints").glob("ckpt-*"))
    assert kept == [f"ckpt-{k:08d}" for k in (1, 3, 6, 7)], "1 and 3 kept; 6 and 7 the two latest"


def test_a_runs_arithmetic_reaches_its_training_and_its_policy(synthetic, tmp_path):
    demos = make_demos(synthetic, tmp_path / "d", 1)
    nets = TransporterConfig(channels=4, crop_px=5, precision="bfloat16")
    config = ImitationConfig(demos=1, iterations=2, learner="transporter")
    trainer = TransporterTrainer(demos, nets, config, tmp_path / "run", "pick-place")
    trainer.run(2)
    saved = {"learner": "demonstrations", "imitation": as_dict(config), "transporter": as_dict(nets)}
    (tmp_path / "run" / "config.json").write_text(json.dumps(saved))
    policy = load_run_policy(tmp_path / "run", synthetic[0]())
    assert trainer.model.precision == policy.model.precision == "bfloat16"
