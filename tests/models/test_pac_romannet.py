"""PAC-RoManNet: shapes, which networks run, the rotation convention, batching, prev_q, action selection."""

import math

import pytest
import torch
import torch.nn.functional as F
from torch import nn

from romannet.models.pac_romannet import (
    HEIGHT_OFFSET,
    HEIGHT_SCALE,
    PACRoManNet,
    greedy_action,
    rank_actions,
    rotate_maps,
    rotation_angles,
    rotation_padding,
    unrotate_maps,
)


def _obs(b=1, h=32, w=32, seed=0):
    g = torch.Generator().manual_seed(seed)
    color = torch.randint(0, 256, (b, h, w, 3), dtype=torch.uint8, generator=g)
    height = torch.rand(b, h, w, generator=g) * 0.06
    return color, height


def _smooth(n, c, h, w, seed=0):
    """A smooth random field (bilinear upsampling of coarse noise): small interpolation error."""
    g = torch.Generator().manual_seed(seed)
    coarse = torch.randn(n, c, h // 8 + 1, w // 8 + 1, generator=g)
    return F.interpolate(coarse, size=(h, w), mode="bicubic", align_corners=True)


def _blob(h, w, row, col, sigma=2.5):
    i = torch.arange(h, dtype=torch.float32).view(-1, 1)
    j = torch.arange(w, dtype=torch.float32).view(1, -1)
    return torch.exp(-((i - row) ** 2 + (j - col) ** 2) / (2 * sigma**2))


def _centroid(m):
    """(row, col) centre of mass of a non-negative (H, W) map."""
    m = m.clamp(min=0)
    i = torch.arange(m.shape[0], dtype=m.dtype).view(-1, 1)
    j = torch.arange(m.shape[1], dtype=m.dtype).view(1, -1)
    total = m.sum()
    return float((m * i).sum() / total), float((m * j).sum() / total)


class HeightShift(nn.Module):
    """Stand-in network: the normalised height channel, rebased to 0 on the table, shifted along +column."""

    def __init__(self, shift=0):
        super().__init__()
        self.shift = shift

    def forward(self, x):
        table = (0.0 - HEIGHT_OFFSET) / HEIGHT_SCALE
        return torch.roll(x[:, 3:4] - table, shifts=self.shift, dims=-1)


# ---------------------------------------------------------------------------------------------------- shapes
def test_padding_and_angles():
    assert rotation_padding(224, 224) == 320  # RoManNet's 224 -> 320
    assert rotation_padding(64, 64) == 92
    assert rotation_padding(32, 32) == 48
    assert rotation_padding(160, 320) == 360
    for n in (32, 64, 100, 224):
        s = rotation_padding(n, n)
        assert s % 4 == 0 and s >= math.ceil(n * math.sqrt(2)) and s - 4 < math.ceil(n * math.sqrt(2))
    a = rotation_angles(18)
    assert a.shape == (18,)
    assert torch.allclose(torch.rad2deg(a), torch.arange(0, 360, 20, dtype=torch.float64))
    assert torch.equal(PACRoManNet(channels=4, rotations=18, primitives=("pick",)).angles, a)


@pytest.mark.parametrize(("b", "h", "w"), [(1, 32, 32), (2, 32, 48)])
def test_forward_shapes_and_requested_keys(b, h, w):
    model = PACRoManNet(channels=8, rotations=4).eval()
    color, height = _obs(b, h, w)
    with torch.no_grad():
        out = model(color, height, None, ["place", "push"])
    assert list(out) == ["place", "push"]
    for q in out.values():
        assert q.shape == (b, 4, h, w)
        assert torch.isfinite(q).all()
    with torch.no_grad():
        q1 = model.forward_rotation(color, height, None, "pick", 3)
    assert q1.shape == (b, h, w)


def test_only_requested_networks_run():
    model = PACRoManNet(channels=4, rotations=3).eval()
    calls = {p: 0 for p in model.nets}

    def counter(name):
        def hook(_module, _inputs, _output):
            calls[name] += 1

        return hook

    for name, net in model.nets.items():
        net.register_forward_hook(counter(name))
    color, height = _obs()
    with torch.no_grad():
        model(color, height, None, ("push", "pick"))
    assert calls == {"push": 1, "pick": 1, "place": 0}  # one batched call each, place never run
    with torch.no_grad():
        model.forward_rotation(color, height, None, "place", 1)
    assert calls == {"push": 1, "pick": 1, "place": 1}


def test_only_named_networks_are_built():
    model = PACRoManNet(channels=4, rotations=2, primitives=("pick", "place"))
    assert set(model.nets) == {"pick", "place"}
    color, height = _obs()
    with pytest.raises(ValueError, match="push"):
        model(color, height, None, ["push"])
    with pytest.raises(ValueError, match="push"):
        model.forward_rotation(color, height, None, "push", 0)
    with pytest.raises(ValueError, match="rotation"):
        model.forward_rotation(color, height, None, "pick", 2)
    with torch.no_grad():
        assert list(model.eval()(color, height)) == ["pick", "place"]  # default: all built ones
    with pytest.raises(ValueError):
        PACRoManNet(channels=4, primitives=("push", "grasp"))


def test_numpy_observations_are_accepted():
    model = PACRoManNet(channels=4, rotations=2, primitives=("pick",)).eval()
    color, height = _obs()
    with torch.no_grad():
        a = model(color.numpy(), height.numpy().astype("float64"), None, ["pick"])["pick"]
        b = model(color, height, None, ["pick"])["pick"]
    assert a.dtype == torch.float32
    torch.testing.assert_close(a, b)


def test_uint8_and_unit_float_colour_agree():
    model = PACRoManNet(channels=4, rotations=2, primitives=("push",)).eval()
    color, height = _obs()
    with torch.no_grad():
        a = model(color, height, None, ["push"])["push"]
        b = model(color.float() / 255.0, height, None, ["push"])["push"]
    torch.testing.assert_close(a, b, atol=1e-5, rtol=1e-5)


@pytest.mark.parametrize("precision", ["bfloat16", "float16"])
def test_half_precision_networks_agree_with_float32_and_return_float32_maps_with_float32_gradients(precision):
    torch.manual_seed(0)
    exact = PACRoManNet(channels=8, rotations=4, primitives=("pick", "place"), dropout=0.0)
    fast = PACRoManNet(channels=8, rotations=4, primitives=("pick", "place"), dropout=0.0, precision=precision)
    fast.load_state_dict(exact.state_dict())
    color, height = _obs(h=32, w=24)
    for mode in ("eval", "train"):
        getattr(exact, mode)(), getattr(fast, mode)()
        a, b = exact(color, height)["place"], fast(color, height)["place"]
        assert b.dtype == torch.float32
        difference, spread = float((a - b).abs().max().detach()), float((a.max() - a.min()).detach())
        assert difference < 0.03 * spread, mode
    b.sum().backward()
    grads = [p.grad for p in fast.parameters() if p.grad is not None]
    assert grads and all(g.dtype == torch.float32 and torch.isfinite(g).all() for g in grads)
    with pytest.raises(ValueError, match="precision"):
        PACRoManNet(channels=4, rotations=2, precision="int8")


# -------------------------------------------------------------------------------------------- prev_q input
def test_prev_q_is_a_fifth_channel_and_none_means_zeros():
    torch.manual_seed(0)
    model = PACRoManNet(channels=4, rotations=2, primitives=("pick",)).eval()
    assert model.in_channels == 5 and model.nets["pick"].conv1.in_channels == 5
    color, height = _obs()
    with torch.no_grad():
        none = model(color, height, None, ["pick"])["pick"]
        zeros = model(color, height, torch.zeros_like(height), ["pick"])["pick"]
        some = model(color, height, torch.rand_like(height), ["pick"])["pick"]
    torch.testing.assert_close(none, zeros)
    assert float((some - none).abs().max()) > 1e-3


def test_romannet_ablation_has_four_channels_and_ignores_prev_q():
    torch.manual_seed(0)
    model = PACRoManNet(channels=4, rotations=2, use_prev_q=False, primitives=("pick",)).eval()
    assert model.in_channels == 4 and model.nets["pick"].conv1.in_channels == 4
    color, height = _obs()
    with torch.no_grad():
        none = model(color, height, None, ["pick"])["pick"]
        some = model(color, height, torch.rand_like(height), ["pick"])["pick"]
    torch.testing.assert_close(none, some, atol=0, rtol=0)


def test_prev_q_receives_no_gradient():
    model = PACRoManNet(channels=4, rotations=2, primitives=("push",))
    color, height = _obs()
    prev = torch.rand_like(height, requires_grad=True)
    model.forward_rotation(color, height, prev, "push", 1).sum().backward()
    assert prev.grad is None


# ------------------------------------------------------------------------------------- rotation convention
def test_rotate_by_quarter_turn_moves_plus_row_to_plus_column():
    n, c, d = 65, 32, 10  # odd size: an exact centre pixel
    x = torch.zeros(1, 1, n, n)
    x[0, 0, c + d, c] = 1.0  # direction +y (rows) from the centre
    y = rotate_maps(x, torch.tensor([math.pi / 2]))[0, 0]
    assert torch.nonzero(y > 0.999).tolist() == [[c, c + d]]  # lands on +x (columns)
    assert float(y.sum()) == pytest.approx(1.0, abs=1e-5)
    # and back
    z = unrotate_maps(y.view(1, 1, n, n), torch.tensor([math.pi / 2]))
    torch.testing.assert_close(z, x, atol=1e-6, rtol=0)


@pytest.mark.parametrize("deg", [0, 30, 90, 135, 200, 300])
def test_rotate_puts_direction_theta_on_plus_column(deg):
    theta = math.radians(deg)
    n, d = 64, 14.0
    c = (n - 1) / 2
    blob = _blob(n, n, c + d * math.sin(theta), c + d * math.cos(theta))
    y = rotate_maps(blob.view(1, 1, n, n), [theta])[0, 0]
    row, col = _centroid(y)
    assert row == pytest.approx(c, abs=0.1)
    assert col == pytest.approx(c + d, abs=0.1)


def test_rotation_is_in_pixels_on_non_square_maps():
    h, w, d = 41, 65, 12  # odd sizes: exact centre pixel (20, 32)
    x = torch.zeros(1, 1, h, w)
    x[0, 0, 20 + d, 32] = 1.0
    y = rotate_maps(x, [math.pi / 2])[0, 0]
    assert torch.nonzero(y > 0.999).tolist() == [[20, 32 + d]]
    x = torch.zeros(1, 1, h, w)
    x[0, 0, 20, 32 + d] = 1.0  # at +x; theta = -90 deg brings -y to +x, so +x goes to +y
    y = rotate_maps(x, [-math.pi / 2])[0, 0]
    assert torch.nonzero(y > 0.999).tolist() == [[20 + d, 32]]


def test_each_batch_element_uses_its_own_angle():
    x = _smooth(1, 2, 32, 32).expand(3, 2, 32, 32).contiguous()
    angles = torch.tensor([0.0, 1.0, 2.5])
    y = rotate_maps(x, angles)
    for k in range(3):
        torch.testing.assert_close(y[k : k + 1], rotate_maps(x[k : k + 1], angles[k : k + 1]))


@pytest.mark.parametrize("rotations", [4, 7, 18])
def test_rotate_unrotate_round_trip_inside_central_disc(rotations):
    n = 64
    x = _smooth(1, 2, n, n).expand(rotations, 2, n, n)
    angles = rotation_angles(rotations)
    back = unrotate_maps(rotate_maps(x, angles), angles)
    i = torch.arange(n).view(-1, 1) - (n - 1) / 2
    j = torch.arange(n).view(1, -1) - (n - 1) / 2
    disc = (i**2 + j**2) < (n / 2 - 2) ** 2
    err = (back - x).abs()[..., disc]
    assert float(err.max()) < 0.05 * float(x.abs().max())
    # a quarter turn is exact
    q = rotate_maps(x[:1], [math.pi / 2])
    # out[i, j] = x[j, n - 1 - i]: torch.rot90 from the row axis towards the column axis
    torch.testing.assert_close(q, torch.rot90(x[:1], k=1, dims=(-2, -1)), atol=1e-5, rtol=0)
    torch.testing.assert_close(unrotate_maps(q, [math.pi / 2]), x[:1], atol=1e-5, rtol=0)


@pytest.mark.parametrize("rotations", [3, 8, 18])
def test_model_round_trip_with_identity_network_covers_the_whole_map(rotations):
    # padding before rotating: the corners survive, the whole map comes back (up to interpolation)
    model = PACRoManNet(channels=4, rotations=rotations, primitives=("push",)).eval()
    model.nets["push"] = HeightShift(0)
    n = 48
    height = (_smooth(1, 1, n, n)[:, 0] * 0.02 + 0.03).clamp(min=0)
    color = torch.zeros(1, n, n, 3, dtype=torch.uint8)
    with torch.no_grad():
        q = model(color, height, None, ["push"])["push"][0]
    expected = (height[0] / HEIGHT_SCALE).expand(rotations, n, n)
    # the map's outermost ring blends with the padding (bilinear, a step at the edge); inside it, corners
    # included, the map comes back
    inner = (slice(None), slice(1, -1), slice(1, -1))
    assert float((q - expected)[inner].abs().max()) < 0.05 * float(expected.max())
    torch.testing.assert_close(q[0], expected[0], atol=1e-5, rtol=0)  # rotation 0 is exact


@pytest.mark.parametrize("rotations", [4, 8])
def test_q_map_of_rotation_r_acts_along_theta_r_in_the_map_frame(rotations):
    # The stand-in net shifts its (canonical-view) height by k pixels along +column, i.e. along the gripper's
    # x axis. Back in the map frame, the Q map of rotation r must be the height shifted by k (cos, sin) in
    # (column, row).
    k, n = 6, 64
    row0, col0 = 30.0, 34.0
    model = PACRoManNet(channels=4, rotations=rotations, primitives=("push",)).eval()
    model.nets["push"] = HeightShift(k)
    height = 0.03 * _blob(n, n, row0, col0).unsqueeze(0)
    color = torch.zeros(1, n, n, 3, dtype=torch.uint8)
    with torch.no_grad():
        q = model(color, height, None, ["push"])["push"][0]
    for r, theta in enumerate(rotation_angles(rotations).tolist()):
        row, col = _centroid(q[r])
        assert col == pytest.approx(col0 + k * math.cos(theta), abs=0.15), r
        assert row == pytest.approx(row0 + k * math.sin(theta), abs=0.15), r
        with torch.no_grad():
            single = model.forward_rotation(color, height, None, "push", r)[0]
        torch.testing.assert_close(single, q[r], atol=1e-6, rtol=0)


# ------------------------------------------------------------------------------------------------- batching
def test_batched_rotations_equal_single_rotation_calls():
    torch.manual_seed(0)
    model = PACRoManNet(channels=8, rotations=6, primitives=("push", "pick")).eval()
    color, height = _obs(b=2)
    prev = torch.rand_like(height)
    with torch.no_grad():
        out = model(color, height, prev, ["push", "pick"])
        for p in ("push", "pick"):
            singles = torch.stack([model.forward_rotation(color, height, prev, p, r) for r in range(6)], 1)
            torch.testing.assert_close(out[p], singles, atol=1e-5, rtol=1e-5)


def test_batch_elements_are_independent_in_eval():
    torch.manual_seed(0)
    model = PACRoManNet(channels=4, rotations=3, primitives=("pick",)).eval()
    color, height = _obs(b=2)
    with torch.no_grad():
        both = model(color, height, None, ["pick"])["pick"]
        first = model(color[:1], height[:1], None, ["pick"])["pick"]
    torch.testing.assert_close(both[:1], first, atol=1e-5, rtol=1e-5)


def test_forward_rotations_scores_the_named_rotations_in_their_order_batched():
    model = PACRoManNet(channels=4, rotations=6, primitives=("pick",), half_turn=("pick",)).eval()
    color, height = _obs()
    with torch.no_grad():
        every = model(color, height, None, ("pick",))["pick"]
        some = model.forward_rotations(color, height, None, "pick", [4, 1, 2])
    torch.testing.assert_close(some, every[:, [4, 1, 2]])
    for wrong in ([], [6], [-1]):
        with pytest.raises(ValueError, match=r"rotations must be indices in \[0, 6\)"):
            model.forward_rotations(color, height, None, "pick", wrong)


def test_forward_rotation_trains_only_its_network():
    torch.manual_seed(0)
    model = PACRoManNet(channels=4, rotations=4, primitives=("push", "pick")).train()
    color, height = _obs()
    q = model.forward_rotation(color, height, None, "pick", 2)
    assert q.requires_grad
    (q[0, 10, 12] - 1.0).square().backward()
    assert all(p.grad is not None for p in model.nets["pick"].parameters())
    assert all(p.grad is None for p in model.nets["push"].parameters())


def test_channels_last_matches_default_layout():
    torch.manual_seed(0)
    fast = PACRoManNet(channels=8, rotations=4, primitives=("push",), channels_last=True).eval()
    plain = PACRoManNet(channels=8, rotations=4, primitives=("push",), channels_last=False).eval()
    plain.load_state_dict(fast.state_dict())
    color, height = _obs()
    with torch.no_grad():
        a, b = fast(color, height)["push"], plain(color, height)["push"]
    torch.testing.assert_close(a, b, atol=1e-5, rtol=1e-5)


# ------------------------------------------------------------------------------------------ action selection
def _flat(scored):
    """A scored action as (primitive, rotation, row, col, q)."""
    return (scored.action.primitive, *scored.action.cell, scored.q)


def test_greedy_action_finds_the_maximum():
    q = {"push": torch.zeros(2, 3, 4), "pick": torch.zeros(2, 3, 4)}
    q["pick"][1, 2, 3] = 5.0
    q["push"][0, 0, 1] = 4.0
    assert _flat(greedy_action(q)) == ("pick", 1, 2, 3, 5.0)


def test_greedy_action_tie_breaking():
    q = {"push": torch.zeros(2, 3, 4), "pick": torch.zeros(2, 3, 4)}
    q["pick"][0, 0, 0] = 2.0
    q["push"][1, 0, 0] = 2.0
    q["push"][0, 2, 1] = 2.0
    assert _flat(greedy_action(q)) == ("push", 0, 2, 1, 2.0)  # first primitive, then lowest flat index
    assert _flat(greedy_action({"pick": q["pick"], "push": q["push"]})) == ("pick", 0, 0, 0, 2.0)
    assert _flat(greedy_action({"place": torch.zeros(3, 2, 2)})) == ("place", 0, 0, 0, 0.0)


def test_greedy_action_refuses_bad_maps():
    with pytest.raises(ValueError):
        greedy_action({"push": torch.zeros(1, 3, 4, 4)})
    with pytest.raises(ValueError):
        greedy_action({})
    bad = torch.zeros(2, 2, 2)
    bad[1, 1, 1] = float("nan")
    with pytest.raises(ValueError, match="NaN"):
        greedy_action({"push": bad})


def test_rank_actions_on_hand_made_maps():
    q = {"push": torch.zeros(2, 2, 3), "place": torch.full((1, 2, 3), -1.0)}
    q["push"][1, 0, 2] = 0.9
    q["place"][0, 1, 1] = 0.7
    q["push"][0, 1, 0] = 0.7
    ranking = rank_actions(q, 3)
    assert _flat(ranking.greedy) == ("push", 1, 0, 2, pytest.approx(0.9))
    assert [_flat(scored) for scored in ranking.top["push"]] == [
        ("push", 1, 0, 2, pytest.approx(0.9)),
        ("push", 0, 1, 0, pytest.approx(0.7)),
        ("push", 0, 0, 0, 0.0),  # many zeros: the lowest index among them
    ]
    assert [_flat(scored) for scored in ranking.top["place"]] == [
        ("place", 0, 1, 1, pytest.approx(0.7)), ("place", 0, 0, 0, -1.0), ("place", 0, 0, 1, -1.0)]
    assert rank_actions(q, 1).top["push"] == [greedy_action(q)]
    assert [len(top) for top in rank_actions(q, 1000).top.values()] == [12, 6]
    assert rank_actions(q).top == {"push": [], "place": []}
    with pytest.raises(ValueError):
        rank_actions(q, -1)


def test_rank_actions_equals_a_full_sort_with_ties_and_masked_cells():
    g = torch.Generator().manual_seed(3)
    q = {p: torch.randint(0, 5, (3, 4, 5), generator=g).float() for p in ("pick", "push", "place")}
    q["push"][torch.rand(3, 4, 5, generator=g) < 0.5] = float("-inf")  # an action mask
    references = {}
    for p, m in q.items():
        ref = []
        for flat, v in enumerate(m.reshape(-1).tolist()):
            r, rest = divmod(flat, 20)
            i, j = divmod(rest, 5)
            ref.append(((-v, flat), (p, r, i, j, v)))
        references[p] = [a for _, a in sorted(ref)]
    for k in (1, 7, 10, 50, 60):
        ranking = rank_actions(q, k)
        assert {p: [_flat(scored) for scored in top] for p, top in ranking.top.items()} == {
            p: ref[:k] for p, ref in references.items()}


def test_a_zero_initialised_head_starts_every_q_map_at_zero_and_draws_the_rest_alike():
    torch.manual_seed(5)
    xavier = PACRoManNet(channels=4, rotations=4, primitives=("push", "pick"))
    torch.manual_seed(5)
    zero = PACRoManNet(channels=4, rotations=4, primitives=("push", "pick"), head_init="zero")
    for name, value in xavier.state_dict().items():
        if "head_conv" in name:
            assert not zero.state_dict()[name].any(), name
        else:
            assert torch.equal(value, zero.state_dict()[name]), name
    color, height = torch.randint(0, 255, (1, 16, 16, 3), dtype=torch.uint8), torch.rand(1, 16, 16) * 0.05
    zero.eval()
    with torch.no_grad():
        assert all(not q.any() for q in zero(color, height).values())
    zero.train()
    loss = zero.forward_rotation(color, height, None, "pick", 1).sub(1.0).pow(2).mean()
    loss.backward()
    assert zero.nets["pick"].head_conv[0].weight.grad.abs().sum() > 0, "it learns from there"
    with pytest.raises(ValueError, match="head_init"):
        PACRoManNet(channels=4, rotations=4, head_init="ones")


def test_a_half_turn_network_rotates_its_inputs_by_r_pi_over_r():
    torch.manual_seed(0)
    model = PACRoManNet(channels=4, rotations=4, primitives=("push", "pick"), half_turn=("pick",))
    torch.testing.assert_close(model.angles_of("pick"), torch.arange(4, dtype=torch.float64) * math.pi / 4)
    torch.testing.assert_close(model.angles_of("push"), rotation_angles(4))
    color, height = torch.randint(0, 255, (1, 16, 16, 3), dtype=torch.uint8), torch.rand(1, 16, 16) * 0.05
    model.eval()
    with torch.no_grad():
        q = model(color, height)
        full = PACRoManNet(channels=4, rotations=4, primitives=("push", "pick"))
        full.load_state_dict(model.state_dict())
        full.eval()
        q_full = full(color, height)
        for r in range(4):
            torch.testing.assert_close(q["pick"][:, r], model.forward_rotation(color, height, None, "pick", r))
    torch.testing.assert_close(q["push"], q_full["push"], msg="the whole-turn network is unchanged")
    torch.testing.assert_close(q["pick"][:, 0], q_full["pick"][:, 0])
    torch.testing.assert_close(q["pick"][:, 2], q_full["pick"][:, 1], msg="r = 2 of 4 half-turn steps is 90 degrees")


def test_an_optimistic_head_starts_every_q_map_at_initial_q_at_every_rotation_and_cell():
    model = PACRoManNet(channels=4, rotations=4, primitives=("push", "pick"), head_init="zero", initial_q=0.5,
                        half_turn=("pick",))
    color, height = torch.randint(0, 255, (1, 16, 16, 3), dtype=torch.uint8), torch.rand(1, 16, 16) * 0.05
    model.eval()
    with torch.no_grad():
        maps = model(color, height)
    assert all(torch.allclose(q, torch.full_like(q, 0.5)) for q in maps.values())
    with pytest.raises(ValueError, match="initial_q needs head_init"):
        PACRoManNet(channels=4, rotations=4, initial_q=0.5)


def test_a_transport_placenet_correlates_its_query_of_the_turned_window_around_the_pick_with_its_keys():
    torch.manual_seed(0)
    model = PACRoManNet(channels=4, rotations=4, primitives=("pick", "place"), place_crop=5, place_features=2)
    model.eval()  # batch norm by its running statistics: a window's features do not depend on the others'
    color, height = _obs(h=12, w=10)
    out = model.transport(color, height, torch.tensor([[6, 4]]))
    assert out.shape == (1, 4, 12, 10) and out.dtype == torch.float32
    raw = model._raw_stack(color, height, None)[:, :4]
    padded = F.pad(raw, (2, 2, 2, 2))  # 16 x 14: GR-ConvNet's sizes are multiples of 4, so 16 x 16 cut back
    keys = model.nets["place"](model._normalise(F.pad(padded, (0, 2, 0, 0))))[..., :16, :14]
    window = padded[:, :, 6 : 6 + 5, 4 : 4 + 5]
    for r in range(4):  # a quarter turn is exact (counter-clockwise from +column towards +row)
        turned = F.pad(torch.rot90(window, k=-r, dims=(2, 3)), (0, 3, 0, 3))  # 5 x 5 -> 8 x 8, cut back
        query = model.nets["place_query"](model._normalise(turned))[0, :, :5, :5]
        direct = F.conv2d(keys, query[None])[0, 0] / math.sqrt(5 * 5 * 2)  # over the products summed
        torch.testing.assert_close(out[0, r], direct, atol=1e-4, rtol=1e-4)


def test_a_transport_placenet_is_scored_by_transport_alone_and_its_settings_are_checked():
    model = PACRoManNet(channels=4, rotations=4, primitives=("pick", "place"), place_crop=3)
    color, height = _obs(h=12, w=12)
    assert model.nets["place"].in_channels == model.nets["place_query"].in_channels == 4
    assert model.nets["place"].heads == 3 and model(color, height, None, ("pick",))["pick"].shape == (1, 4, 12, 12)
    with pytest.raises(ValueError, match="transport"):
        model(color, height, None, ("place",))
    with pytest.raises(ValueError, match="forward"):
        PACRoManNet(channels=4, rotations=4).transport(color, height, torch.tensor([[1, 1]]))
    for settings in ({"place_crop": 4}, {"place_crop": -1}, {"place_crop": 3, "place_features": 0},
                     {"place_crop": 3, "head_init": "zero"}):
        with pytest.raises(ValueError, match="place_crop"):
            PACRoManNet(channels=4, rotations=4, **settings)
    assert PACRoManNet(channels=4, rotations=4, primitives=("pick",), place_crop=3).place_crop == 0, "no PlaceNet"
