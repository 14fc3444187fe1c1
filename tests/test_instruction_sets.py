"""The DA-RNN kernel's vector instruction sets (plain, AVX2, AVX-512): every level this CPU has
gives the same bits, on random weights of every framework's shape and on a trained demo run;
the level can be lowered and raised back, and bad names are refused."""

from __future__ import annotations

import functools

import numpy as np
import pytest
import torch

from masi_fast import darnn
from masi_model.model import DARNN, fast

pytestmark = pytest.mark.usefixtures("one_torch_thread")


def _levels() -> list[str]:
    """The levels this CPU has, the widest first (what every other is compared with)."""
    widest = darnn.instruction_set()
    return list(darnn.INSTRUCTION_SETS[: darnn.INSTRUCTION_SETS.index(widest) + 1])[::-1]


@pytest.fixture
def restore_level():
    yield
    darnn.limit_instruction_set("avx512")


def _at_every_level(predict) -> list[tuple[str, list[np.ndarray]]]:
    """``predict()``'s arrays at each level, widest first."""
    out = []
    for level in _levels():
        assert darnn.limit_instruction_set(level) == level
        out.append((level, [np.asarray(a) for a in predict()]))
    darnn.limit_instruction_set("avx512")
    return out


def _assert_same_bits(results: list[tuple[str, list[np.ndarray]]]) -> None:
    (widest, want), *rest = results
    for level, got in rest:
        for a, b in zip(want, got):
            assert a.dtype == b.dtype and a.shape == b.shape
            assert a.tobytes() == b.tobytes(), f"{level} differs from {widest}"


def test_the_level_is_reported_lowered_and_raised_back(restore_level):
    widest = darnn.instruction_set()
    assert widest in darnn.INSTRUCTION_SETS
    assert darnn.limit_instruction_set("plain") == "plain"
    assert darnn.instruction_set() == "plain"
    # the CPU's own limit still holds: asking for the widest gives what the CPU has
    assert darnn.limit_instruction_set("avx512") == widest


def test_bad_levels_are_refused(restore_level):
    before = darnn.instruction_set()
    with pytest.raises(ValueError, match="widest must be one of"):
        darnn.limit_instruction_set("sse4")
    with pytest.raises(TypeError, match="widest must be a str"):
        darnn.limit_instruction_set(2)  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="widest must be 'plain', 'avx2' or 'avx512'"):
        darnn._masi_fast.limit_instruction_set("AVX2")  # the binding's own check
    assert darnn.instruction_set() == before


def _moved(model: DARNN, seed: int) -> DARNN:
    """Weights moved off their start (the residual rules' output layer starts at zero)."""
    g = torch.Generator().manual_seed(seed)
    with torch.no_grad():
        for p in model.parameters():
            p.add_(0.03 * torch.randn(p.shape, generator=g))
    return model.eval()


@pytest.mark.parametrize("framework", ["ts", "QTC-4", "QTC-6"])
def test_every_level_gives_the_same_bits(framework, restore_level):
    # the demo's sizes (hidden 64: the products' 6-row and 2-block tiles; embedding 16: the
    # folded feedback), 13 samples (two 6-sample chunks and one sample alone)
    torch.manual_seed(3)
    g = torch.Generator().manual_seed(5)
    b, th, n = 13, 5, 8
    if framework == "ts":
        model = _moved(DARNN(n, th, 48, hidden=64, residual="velocity", coord_features="motion"), 7)
        x = torch.randn(b, th, n, 2, generator=g)
        mask = torch.rand(b, th, n, generator=g) > 0.2
        mask[:, -1, 0] = True
        x = torch.where(mask[..., None], x, torch.zeros_like(x))
        results = _at_every_level(lambda: [fast.forward(model, x, mask, "rust")])
    else:
        classes = 82 if framework == "QTC-4" else 730
        model = DARNN(
            n,
            th,
            48,
            n_classes=classes,
            hidden=64,
            embedding_dim=16,
            output="factored",
            persistence_skip=True,
            decode="min_distance",
        )
        model = _moved(model, 7)
        x = torch.randint(0, classes, (b, th, n), generator=g)
        x[:3] = classes - 1  # fake series: impossible over the whole history
        results = _at_every_level(
            lambda: [fast.forward(model, x, engine="rust"), *fast.forward_decoded(model, x)]
        )
    assert all(np.isfinite(a).all() for a in results[0][1] if a.dtype.kind == "f")
    _assert_same_bits(results)


def _rust_forward(model: DARNN, batch: dict) -> list[torch.Tensor]:
    """A batch's predictions by the kernel: logits (with the velocity prior where the model
    reads it) or coordinates."""
    if model.categorical:
        return [fast.forward(model, batch["x"], engine="rust", prior=batch.get("prior"))]
    return [fast.forward(model, batch["x"], batch["x_mask"], "rust")]


def test_a_trained_demo_predicts_the_same_bits_at_every_level(quick_demo, restore_level):
    # what users run; a quick demo may keep a model's untrained start (an output layer of
    # zeros makes the products' bits invisible), so the random weights above are the sharp
    # check (a wrong AVX-512 tile fails them, not this)
    from conftest import trained_models

    checked = 0
    for _, model, batch in trained_models(quick_demo, 100):
        _assert_same_bits(_at_every_level(functools.partial(_rust_forward, model, batch)))
        checked += 1
    assert checked >= 6
