import math

import pytest
import torch

from romannet.models.transport import correlate
from romannet.models.transporter import ResNetFCN, Transporter


def maps(h=13, w=9, seed=0):
    g = torch.Generator().manual_seed(seed)
    color = torch.randint(0, 256, (1, h, w, 3), generator=g, dtype=torch.uint8)
    height = torch.rand(1, h, w, generator=g) * 0.05
    return color, height


def test_the_fcn_keeps_any_map_size():
    net = ResNetFCN(4, 3, channels=4)
    for h, w in ((13, 9), (16, 8), (7, 30)):
        assert net(torch.zeros(2, 4, h, w)).shape == (2, 3, h, w)


def test_output_shapes():
    torch.manual_seed(0)
    model = Transporter(rotations=6, channels=4, crop=5, primitives=("pick", "place", "push"))
    color, height = maps()
    assert model.attention(color, height).shape == (1, 1, 13, 9)
    assert model.attention(color, height, "push").shape == (1, 6, 13, 9)
    assert model.transport(color, height, torch.tensor([[0, 8]])).shape == (1, 6, 13, 9)


def test_an_even_crop_is_refused():
    with pytest.raises(ValueError, match="odd"):
        Transporter(rotations=4, crop=4)


def test_the_correlation_equals_a_direct_sum():
    g = torch.Generator().manual_seed(1)
    b, r, f, k, h, w = 2, 3, 2, 3, 4, 5
    keys = torch.randn(b, f, h + k - 1, w + k - 1, generator=g)
    queries = torch.randn(b, r, f, k, k, generator=g)
    out = correlate(keys, queries)
    direct = torch.zeros(b, r, h, w)
    for n in range(b):
        for q in range(r):
            for i in range(h):
                for j in range(w):
                    direct[n, q, i, j] = (keys[n, :, i : i + k, j : j + k] * queries[n, q]).sum()
    torch.testing.assert_close(out, direct)


def test_the_transport_correlates_the_turned_window_around_the_pick_with_the_keys():
    torch.manual_seed(0)
    model = Transporter(rotations=4, channels=4, crop=5)
    color, height = maps()
    pick = torch.tensor([[6, 4]])
    out = model.transport(color, height, pick)
    padded = torch.nn.functional.pad(model._raw(color, height), (2, 2, 2, 2))
    keys = model.nets["key"](model._normalise(padded))
    # a quarter turn is exact: the window of the unpadded map around the pick, turned by r quarter turns
    # (counter-clockwise from +column towards +row)
    window = padded[:, :, 6 : 6 + 5, 4 : 4 + 5]
    for r in range(4):
        turned = torch.rot90(window, k=-r, dims=(2, 3))
        query = model.nets["query"](model._normalise(turned))[0]
        direct = torch.nn.functional.conv2d(keys, query[None])[0, 0]
        torch.testing.assert_close(out[0, r], direct, atol=1e-4, rtol=1e-4)


def test_a_pick_at_a_known_cell_is_learned_in_a_few_adam_steps():
    torch.manual_seed(0)
    model = Transporter(rotations=4, channels=8, crop=5, primitives=("pick",))
    color, height = maps()
    optimizer = torch.optim.Adam(model.parameters(), lr=3e-3)
    label = 3 * 9 + 7  # row 3, column 7
    for _ in range(60):
        optimizer.zero_grad()
        logits = model.attention(color, height)[0, 0].reshape(-1)
        loss = torch.logsumexp(logits, 0) - logits[label]
        loss.backward()
        optimizer.step()
    assert int(torch.argmax(model.attention(color, height)[0, 0].reshape(-1))) == label
    assert float(loss.detach()) < math.log(13 * 9)


def test_an_unknown_precision_is_refused():
    with pytest.raises(ValueError, match="precision must be one of"):
        Transporter(rotations=4, channels=4, crop=5, precision="int8")


def test_bfloat16_gives_float32_logits_near_the_float32_ones():
    torch.manual_seed(0)
    default = Transporter(rotations=4, channels=4, crop=5, primitives=("pick", "place", "push"))
    variant = Transporter(rotations=4, channels=4, crop=5, primitives=("pick", "place", "push"), precision="bfloat16")
    variant.load_state_dict(default.state_dict())
    color, height = maps(16, 12)

    def logits(model):
        return (model.attention(color, height), model.transport(color, height, torch.tensor([[3, 7]])),
                model.attention(color, height, "push"))

    for name, ours, theirs in zip(("pick", "place", "push"), logits(variant), logits(default), strict=True):
        assert ours.dtype == torch.float32, name
        assert (ours - theirs).abs().max() <= 0.05 * theirs.abs().max(), name
        assert not torch.equal(ours, theirs), f"{name}: the arithmetic did change"
