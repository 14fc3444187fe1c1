"""The DA-RNN: shapes, gradients, the two attentions and the decoder's causality."""

from __future__ import annotations

import pytest
import torch

from masi_model.model import DARNN

pytestmark = pytest.mark.usefixtures("one_torch_thread")


def _cat(seed: int = 0, n: int = 4, th: int = 5, tf: int = 3, c: int = 82) -> DARNN:
    torch.manual_seed(seed)
    return DARNN(n, th, tf, n_classes=c, hidden=16, embedding_dim=6)


def _ts(seed: int = 0, n: int = 4, th: int = 5, tf: int = 3) -> DARNN:
    torch.manual_seed(seed)
    return DARNN(n, th, tf, hidden=16)


@pytest.mark.parametrize("c", [82, 730])
def test_categorical_shapes_and_gradients(c):
    m = _cat(c=c)
    x = torch.randint(0, c, (7, 5, 4))
    out, att = m(x, return_attention=True)
    assert out.shape == (7, 3, 4, c)
    assert att["input"].shape == (7, 5, 4)
    assert att["temporal"].shape == (7, 3, 5)
    y = torch.randint(0, c, (7, 3, 4))
    loss = torch.nn.functional.cross_entropy(out.reshape(-1, c), y.reshape(-1))
    loss.backward()
    for name, p in m.named_parameters():
        assert p.grad is not None, name
        assert torch.isfinite(p.grad).all(), name
        # every part of the network takes part (attention included)
        assert p.grad.abs().sum() > 0, name


def test_coordinate_shapes_and_gradients():
    m = _ts()
    x = torch.randn(3, 5, 4, 2)
    out = m(x)
    assert out.shape == (3, 3, 4, 2) and out.dtype == torch.float32
    out.pow(2).mean().backward()
    assert all(p.grad is not None and p.grad.abs().sum() > 0 for p in m.parameters())


def test_input_attention_is_a_distribution_over_series_and_changes():
    m = _ts(n=5)
    x = torch.randn(4, 5, 5, 2)
    _, att = m(x, return_attention=True)
    a = att["input"]  # (B, T_h, n)
    assert a.shape[-1] == 5  # over the series axis, not a size-1 axis
    torch.testing.assert_close(a.sum(-1), torch.ones(4, 5))
    assert (a >= 0).all()
    assert not torch.allclose(a, torch.full_like(a, 1 / 5))  # not uniform: not switched off
    # depends on the input ...
    _, att2 = m(x + torch.randn_like(x), return_attention=True)
    assert (att2["input"] - a).abs().max() > 1e-4
    # ... and on the encoder state: the same series give different weights at different steps
    assert (a[:, 1:] - a[:, :1]).abs().max() > 1e-4


def test_temporal_attention_is_a_distribution_over_time_and_changes():
    m = _cat(n=3, th=6, tf=4)
    x = torch.randint(0, 82, (5, 6, 3))
    _, att = m(x, return_attention=True)
    b = att["temporal"]  # (B, T_f, T_h)
    assert b.shape[-1] == 6
    torch.testing.assert_close(b.sum(-1), torch.ones(5, 4))
    assert (b >= 0).all() and (b < 1).all()
    assert not torch.allclose(b, torch.full_like(b, 1 / 6))  # not uniform over time
    _, att2 = m(torch.randint(0, 82, (5, 6, 3)), return_attention=True)
    assert (att2["temporal"] - b).abs().max() > 1e-5
    # each future step has its own context: weights differ between decoder steps
    assert (b[:, 1:] - b[:, :1]).abs().max() > 1e-5


def test_prediction_depends_on_history_order():
    m = _ts()
    x = torch.randn(2, 5, 4, 2)
    assert not torch.allclose(m(x), m(x.flip(1)))


@pytest.mark.parametrize("categorical", [True, False])
def test_teacher_forcing_has_no_off_by_one(categorical):
    """Output at future step t never sees the true value at t (or later), only up to t-1."""
    m = _cat() if categorical else _ts()
    x = torch.randint(0, 82, (2, 5, 4)) if categorical else torch.randn(2, 5, 4, 2)
    y = torch.randint(0, 82, (2, 3, 4)) if categorical else torch.randn(2, 3, 4, 2)
    base = m(x, y=y, teacher_forcing=1.0)
    for t in range(3):
        y2 = y.clone()
        y2[:, t] = (y2[:, t] + 7) % 82 if categorical else y2[:, t] + 1.0
        out = m(x, y=y2, teacher_forcing=1.0)
        torch.testing.assert_close(out[:, : t + 1], base[:, : t + 1])  # steps <= t unaffected
        if t + 1 < 3:
            assert (out[:, t + 1] - base[:, t + 1]).abs().max() > 1e-6  # t+1 reads y[t]
    # without teacher forcing the true future is never read
    torch.testing.assert_close(m(x, y=y), m(x))


def test_first_decoder_input_is_last_observation():
    """The decoder starts from the last history step: changing it changes step 1."""
    m = _ts()
    x = torch.randn(2, 5, 4, 2)
    x2 = x.clone()
    x2[:, -1] += 0.5
    assert (m(x)[:, 0] - m(x2)[:, 0]).abs().max() > 1e-6


def test_bad_inputs():
    m = _cat()
    with pytest.raises(ValueError, match="shape"):
        m(torch.randint(0, 82, (2, 4, 4)))
    with pytest.raises(TypeError, match="integer"):
        m(torch.zeros(2, 5, 4))
    with pytest.raises(ValueError, match="teacher_forcing"):
        m(torch.randint(0, 82, (2, 5, 4)), teacher_forcing=0.5)
    with pytest.raises(ValueError, match="y must have shape"):
        m(
            torch.randint(0, 82, (2, 5, 4)),
            y=torch.zeros(2, 2, 4, dtype=torch.long),
            teacher_forcing=0.5,
        )
    with pytest.raises(TypeError, match="float"):
        _ts()(torch.zeros(2, 5, 4, 2, dtype=torch.int64))
    with pytest.raises(ValueError, match="history"):
        DARNN(3, 1, 2)  # a size-1 temporal softmax is refused
    with pytest.raises(ValueError, match="n_classes"):
        DARNN(3, 4, 2, n_classes=1)
    with pytest.warns(UserWarning, match="single series"):
        DARNN(1, 4, 2)


def test_init_args_rebuild_same_architecture():
    m = _cat()
    m2 = DARNN(**m.init_args)
    m2.load_state_dict(m.state_dict())
    x = torch.randint(0, 82, (2, 5, 4))
    torch.testing.assert_close(m(x), m2(x))


def test_residual_zero_output_stands_still():
    torch.manual_seed(0)
    m = DARNN(3, 4, 5, hidden=8, residual=True)
    with torch.no_grad():
        m.v_y.weight.zero_()
        m.v_y.bias.zero_()
    x = torch.randn(2, 4, 3, 2)
    out = m(x)
    torch.testing.assert_close(out, x[:, -1:].expand(-1, 5, -1, -1))
    # the displacement accumulates: a constant output bias moves every step by the same amount
    with torch.no_grad():
        m.v_y.bias.fill_(0.5)
    steps = m(x) - x[:, -1:]
    torch.testing.assert_close(steps[:, :, 0, 0], 0.5 * torch.arange(1, 6.0).expand(2, 5))
    assert DARNN(**m.init_args).residual
    with pytest.raises(ValueError, match="residual"):
        DARNN(3, 4, 5, n_classes=82, residual=True)
