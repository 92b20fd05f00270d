"""The environments in the learning libraries of the ecosystem (each test skips where its library is absent)."""

import gymnasium
import numpy as np
import pytest

import romannet.envs  # noqa: F401  (registers the ids)


@pytest.fixture
def stacking():
    env = gymnasium.make("romannet/BlockStacking-v0", preset="cpu", goal_height=2)
    yield env
    env.close()


def test_stable_baselines3_check_env_accepts_an_environment(stacking):
    env_checker = pytest.importorskip("stable_baselines3.common.env_checker")
    with pytest.warns(UserWarning, match="observation height has an unconventional shape"):  # (H, W): a map
        env_checker.check_env(stacking)


def test_maskable_ppo_reads_the_action_masks_through_the_wrappers(stacking):
    pytest.importorskip("sb3_contrib")
    import torch
    from sb3_contrib.common.maskable.distributions import MaskableMultiCategoricalDistribution
    from sb3_contrib.common.maskable.utils import get_action_masks, is_masking_supported

    _, info = stacking.reset(seed=0)
    assert is_masking_supported(stacking)
    masks = get_action_masks(stacking)
    assert np.array_equal(masks, info["action_mask"])
    nvec = stacking.action_space.nvec.tolist()
    distribution = MaskableMultiCategoricalDistribution(nvec).proba_distribution(torch.zeros(1, sum(nvec)))
    distribution.apply_masking(masks[None])
    primitives = torch.stack([distribution.sample()[0, 0] for _ in range(200)])
    assert set(primitives.tolist()) == {0, 1}  # push and pick; place, with nothing held, never


def test_torchrl_gym_env_builds_an_environment_and_its_specs_hold():
    pytest.importorskip("torchrl")
    from torchrl.envs import GymEnv
    from torchrl.envs.utils import check_env_specs

    env = GymEnv("romannet/BlockStacking-v0", preset="cpu", goal_height=2)  # it passes frameskip, then retries
    assert env.action_spec.shape == (3 + 8 + 64 + 64,)
    check_env_specs(env)
    env.close()
