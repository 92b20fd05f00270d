import dataclasses
import math

import numpy as np
import pytest
from scipy.signal import convolve2d

from romannet.learning.rewards import (
    TPGConfig,
    anisotropic_gaussian,
    baseline_reward,
    expected_reward,
    gaussian_smoothed_reward,
    metres_to_pixels,
    task_progress_reward,
    tpg_reward_map,
)


def test_task_progress_reward_is_weight_times_success_times_progress():
    assert task_progress_reward(0.5, True, 1.0, 0.75) == 0.5
    assert task_progress_reward(1.0, True, 0.75, 0.75) == 0.75, "progress kept, not reversed"
    assert task_progress_reward(1.0, False, 0.75, 0.5) == 0.0


def test_a_progress_offset_rewards_success_before_any_progress_and_keeps_the_goal_at_the_weight():
    assert task_progress_reward(0.5, True, 0.0, 0.0, progress_offset=1.0) == 0.25, "W (0 + 1) / (1 + 1)"
    assert task_progress_reward(1.0, True, 1.0, 0.9, progress_offset=1.0) == 1.0
    assert task_progress_reward(1.0, False, 0.5, 0.0, progress_offset=1.0) == 0.0
    assert task_progress_reward(1.0, True, 0.25, 0.5, progress_offset=1.0) == 0.0, "reversal still earns nothing"
    with pytest.raises(ValueError, match="progress_offset"):
        task_progress_reward(1.0, True, 0.5, 0.0, progress_offset=-0.5)


def test_task_progress_reward_is_zero_when_progress_is_reversed():
    assert task_progress_reward(1.0, True, 0.25, 0.5) == 0.0, "a successful pick off the stack earns nothing"


@pytest.mark.parametrize(("weight", "progress", "previous"), [(-0.1, 0.5, 0.0), (1.0, -0.01, 0.0), (1.0, 1.01, 0.0),
                                                            (1.0, 0.5, 1.2)])
def test_task_progress_reward_rejects_bad_inputs(weight, progress, previous):
    with pytest.raises(ValueError):
        task_progress_reward(weight, True, progress, previous)


def test_gaussian_peak_normalisation_is_one_at_the_centre():
    g = anisotropic_gaussian((32, 40), (10, 20), 0.3, 4.0, 2.0, "peak")
    assert g.shape == (32, 40)
    assert g.dtype == np.float32
    assert g[10, 20] == pytest.approx(1.0)
    assert g.max() == g[10, 20]


def test_gaussian_paper_normalisation_is_the_density_of_eq_4():
    sx, sy = 4.0, 2.0
    g = anisotropic_gaussian((101, 101), (50, 50), 0.4, sx, sy, "paper")
    assert g[50, 50] == pytest.approx(1.0 / (2.0 * math.pi * 8.0), rel=1e-6)
    assert g[50, 50] == pytest.approx(0.0199, abs=1e-4)  # the figure quoted in the module docstring
    assert g.sum(dtype=np.float64) == pytest.approx(1.0, abs=1e-4)  # a density integrates to 1


def test_gaussian_x_axis_follows_the_gripper_at_theta_zero():
    g = anisotropic_gaussian((41, 41), (20, 20), 0.0, 6.0, 3.0, "peak")
    # theta = 0: the gripper's x axis is +x, i.e. along the columns
    assert g[20, 26] == pytest.approx(math.exp(-0.5), rel=1e-6)
    assert g[20, 14] == pytest.approx(math.exp(-0.5), rel=1e-6)
    assert g[23, 20] == pytest.approx(math.exp(-0.5), rel=1e-6)


def test_gaussian_x_axis_follows_the_gripper_at_quarter_turn():
    g = anisotropic_gaussian((41, 41), (20, 20), math.pi / 2, 6.0, 3.0, "peak")
    # theta = pi/2: the gripper's x axis is +y, i.e. along the rows
    assert g[26, 20] == pytest.approx(math.exp(-0.5), rel=1e-6)
    assert g[20, 23] == pytest.approx(math.exp(-0.5), rel=1e-6)


def test_gaussian_rotation_is_counter_clockwise_from_x_to_y():
    sx, sy = 6.0, 2.0
    g = anisotropic_gaussian((41, 41), (20, 20), math.pi / 4, sx, sy, "peak")
    # the point (d_col, d_row) = (3, 3) lies on the gripper's x axis at 45 degrees; (3, -3) across it
    along = math.hypot(3, 3)
    assert g[23, 23] == pytest.approx(math.exp(-(along**2) / (2 * sx**2)), rel=1e-5)
    assert g[17, 23] == pytest.approx(math.exp(-(along**2) / (2 * sy**2)), rel=1e-5)


@pytest.mark.parametrize("normalisation", ["paper", "peak"])
def test_smoothed_reward_equals_the_convolution_of_the_spike_map(normalisation):
    shape, center, theta, sx, sy, spike = (24, 30), (3, 27), 0.7, 5.0, 2.5, 0.8
    spike_map = np.zeros(shape)
    spike_map[center] = spike
    h, w = shape
    kernel = anisotropic_gaussian((2 * h - 1, 2 * w - 1), (h - 1, w - 1), theta, sx, sy, normalisation)
    full = convolve2d(spike_map, kernel.astype(np.float64), mode="full")
    convolved = full[h - 1 : 2 * h - 1, w - 1 : 2 * w - 1]
    smoothed = gaussian_smoothed_reward(spike, shape, center, theta, sx, sy, normalisation)
    np.testing.assert_allclose(smoothed, convolved, rtol=1e-6, atol=1e-9)


def test_tpg_with_paper_normalisation_keeps_only_the_spike_meaningful():
    spike = 1.0
    r = tpg_reward_map(spike, (64, 64), (32, 32), 0.0, 4.0, 2.0, "paper")
    assert r.dtype == np.float32
    assert r[32, 32] == pytest.approx(spike)
    off_centre = r.copy()
    off_centre[32, 32] = 0.0
    assert off_centre.max() < 0.02 * spike
    assert r[32, 33] == pytest.approx(spike * math.exp(-1 / 32) / (2 * math.pi * 8), rel=1e-5)


def test_tpg_with_peak_normalisation_is_the_smoothed_spike():
    spike, args = 0.5, ((48, 48), (20, 30), 1.1, 8.0, 4.0, "peak")
    r = tpg_reward_map(spike, *args)
    np.testing.assert_allclose(r, gaussian_smoothed_reward(spike, *args), rtol=1e-7)
    assert r[20, 30] == pytest.approx(spike)


def test_tpg_of_a_zero_reward_is_zero_everywhere():
    assert not tpg_reward_map(0.0, (16, 16), (4, 5), 0.2, 3.0, 1.5, "peak").any()


@pytest.mark.parametrize(("spike", "center"), [(-1.0, (2, 2)), (1.0, (16, 2)), (1.0, (-1, 2))])
def test_tpg_rejects_negative_spikes_and_pixels_outside_the_map(spike, center):
    with pytest.raises(ValueError):
        tpg_reward_map(spike, (16, 16), center, 0.0, 3.0, 1.5, "peak")


def test_gaussian_rejects_bad_sigmas_and_normalisations():
    with pytest.raises(ValueError):
        anisotropic_gaussian((8, 8), (4, 4), 0.0, 0.0, 1.0)
    with pytest.raises(ValueError):
        anisotropic_gaussian((8, 8), (4, 4), 0.0, 2.0, 1.0, "sum")  # type: ignore[arg-type]


def test_expected_reward_propagates_the_future_only_after_a_positive_reward():
    assert expected_reward(1.0, 0.8, 0.5) == pytest.approx(1.4)
    assert expected_reward(0.5, 2.0, 0.65) == pytest.approx(1.8)
    assert expected_reward(0.0, 5.0, 0.5) == 0.0


def test_expected_reward_rejects_a_bad_discount():
    with pytest.raises(ValueError):
        expected_reward(1.0, 1.0, 1.5)


def test_baseline_reward_is_the_success_indicator():
    assert baseline_reward(True) == 1.0
    assert baseline_reward(False) == 0.0


def test_tpg_config_defaults():
    cfg = TPGConfig()
    assert (cfg.weight("push"), cfg.weight("pick"), cfg.weight("place")) == (0.5, 1.0, 1.0)
    assert cfg.sigma_y_m == 0.01
    assert cfg.anisotropy == 2.0
    assert cfg.sigma_x_m == pytest.approx(0.02)
    assert cfg.normalisation == "peak"
    assert cfg.sigmas_px(0.002) == pytest.approx((10.0, 5.0))


def test_tpg_config_is_frozen_and_validated():
    cfg = TPGConfig()
    with pytest.raises(dataclasses.FrozenInstanceError):
        cfg.anisotropy = 3.0  # type: ignore[misc]
    with pytest.raises(ValueError):
        TPGConfig(normalisation="sum")  # type: ignore[arg-type]
    with pytest.raises(ValueError):
        TPGConfig(sigma_y_m=0.0)
    with pytest.raises(ValueError):
        cfg.weight("throw")  # type: ignore[arg-type]


def test_metres_to_pixels():
    assert metres_to_pixels(0.01, 0.002) == pytest.approx(5.0)
    assert metres_to_pixels(0.01, 0.003125) == pytest.approx(3.2)
    with pytest.raises(ValueError):
        metres_to_pixels(0.01, 0.0)
