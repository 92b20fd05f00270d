"""Learning on a device: float16's grad scaler, checkpoints that move between devices, one transfer a decision."""

import numpy as np
import pytest
import torch

import romannet.models.pac_romannet as pac_romannet
from romannet.config import load_config
from romannet.devices import resolve_device
from romannet.envs import ManipulationEnv
from romannet.learning.agent import Agent, build_model, make_exploration
from romannet.learning.checkpoint import load_checkpoint
from romannet.learning.config import LearningConfig, ModelConfig
from romannet.learning.step import LearningStep, make_grad_scaler
from romannet.learning.trainer import Trainer
from romannet.models import PRECISIONS, PACRoManNet
from romannet.sim.actions import PixelAction
from romannet.tasks import make_task

SMALL_MODEL = ModelConfig(channels=4)
LEARNING = LearningConfig(checkpoint_every=1000, replay_capacity=50)
#: (the device a run is trained on, the one it resumes on): both halves of the CUDA pairs need a GPU.
MOVES = [("cpu", "cpu"), pytest.param("cpu", "cuda", marks=pytest.mark.cuda),
         pytest.param("cuda", "cpu", marks=pytest.mark.cuda)]


@pytest.fixture(scope="module")
def env():
    environment = ManipulationEnv(make_task("block-stacking", goal_height=2), sim=load_config("cpu").sim, rotations=4)
    yield environment
    environment.close()


def test_only_float16_networks_scale_their_loss():
    for precision in PRECISIONS:
        model = PACRoManNet(channels=4, rotations=2, primitives=("pick",), precision=precision)
        assert make_grad_scaler(model).is_enabled() == (precision == "float16"), precision


def test_a_float16_learning_step_scales_the_loss_and_trains(env):
    torch.manual_seed(0)
    model = build_model(ModelConfig(channels=4, precision="float16"), env)
    step = LearningStep(model, LEARNING, env.action_grid)
    assert step.scaler.is_enabled() and step.scaler.get_scale() == 2.0**16
    observation, _ = env.reset(seed=1)
    before = {key: value.clone() for key, value in model.state_dict().items()}
    height = observation["height"]
    loss, prediction = step.learn(observation["color"], height, np.zeros_like(height), PixelAction("pick", 1, 30, 30),
                                  0.8)
    assert np.isfinite(loss) and np.isfinite(prediction)
    assert any(not torch.equal(value, model.state_dict()[key]) for key, value in before.items()), "it learned"
    step.reset_optimizer()
    assert step.scaler.is_enabled() and step.scaler.get_scale() == 2.0**16, "a fresh scaler with the optimiser"


@pytest.mark.parametrize("precision", ["float32", "float16"])
def test_a_checkpoint_keeps_the_loss_scale_of_float16_networks_only(env, tmp_path, precision):
    trainer = Trainer(env, ModelConfig(channels=4, precision=precision), LEARNING, tmp_path, "cpu")
    trainer.run(3)
    state = load_checkpoint(tmp_path).state
    assert ("grad_scaler" in state) == (precision == "float16")
    resumed = Trainer(env, ModelConfig(channels=4, precision=precision), LEARNING, tmp_path, "cpu")
    resumed.resume()
    assert resumed.learning_step.scaler.state_dict() == trainer.learning_step.scaler.state_dict()


@pytest.mark.parametrize(("trained", "resumed_on"), MOVES)
def test_a_run_resumes_on_another_device_from_the_hosts_copy_of_its_weights(env, tmp_path, trained, resumed_on):
    first = Trainer(env, SMALL_MODEL, LEARNING, tmp_path, trained)
    first.run(3)
    second = Trainer(env, SMALL_MODEL, LEARNING, tmp_path, resumed_on)
    second.resume()
    device = resolve_device(resumed_on)
    assert second.model.device == device and second.iteration == 3
    for key, value in first.model.state_dict().items():
        assert torch.equal(value.cpu(), second.model.state_dict()[key].cpu()), key
    momenta = [state["momentum_buffer"] for state in second.learning_step.optimizer.state.values()]
    assert momenta and all(buffer.device == device for buffer in momenta), "the optimiser follows its parameters"
    second.run(5)
    assert second.iteration == 5


def test_a_decision_comes_back_to_the_host_in_one_transfer(env, monkeypatch):
    transfers = []
    fetch = pac_romannet.fetch

    def counted(*tensors):
        transfers.append(len(tensors))
        return fetch(*tensors)

    monkeypatch.setattr(pac_romannet, "fetch", counted)
    torch.manual_seed(0)
    learning = LearningConfig(initial_epsilon=1.0)  # explores: the top k of every network comes back too
    agent = Agent(build_model(SMALL_MODEL, env), learning, lambda pending, q: None, make_exploration(learning),
                  np.random.default_rng(0))
    observation, info = env.reset(seed=1)
    decision = agent.act(observation, info)
    assert decision.explored and len(transfers) == 1
    assert isinstance(agent.prev_q, np.ndarray) and agent.prev_q.dtype == np.float32, "the chosen map, on the host"
