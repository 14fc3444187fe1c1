"""masi's training options each change what they claim (tiny data, no training unless said).

Rust-vs-Rust caveat: the QTC labels here come from masi_fast's kernels on both sides; they
check the relabelling/invariance rules, not the encoder (that is test_qtc*.py's job).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch

import masi_fast
from masi_model.evaluation.baselines import ConstantVelocity
from masi_model.evaluation.labels import qtc_from_coords
from masi_model.model import DARNN, decoding, motion
from masi_model.training import TrainConfig, augment, learning_rate
from masi_model.training.losses import batch_loss, loss_terms, membership_term

pytestmark = pytest.mark.usefixtures("one_torch_thread")


def _coords(b=6, t=5, s=4, seed=0, missing=True):
    g = torch.Generator().manual_seed(seed)
    x = torch.cumsum(torch.randn(b, t, s, 2, generator=g) * 0.3, dim=1)
    mask = torch.ones(b, t, s, dtype=torch.bool)
    if missing:
        mask[0, -1, 1] = False  # gone at the last step
        mask[1, :, 2] = False  # never seen (fake)
        mask[2, -2, 3] = False  # a gap before the last step
    return torch.where(mask.unsqueeze(-1), x, torch.zeros_like(x)), mask


def test_heading_frame_maps_the_egos_last_velocity_to_plus_x():
    x, mask = _coords()
    angle = motion.heading(x, mask)
    v = motion.rotate(x[:, -1, 0] - x[:, -2, 0], -angle)
    assert torch.allclose(v[:, 1], torch.zeros(6), atol=1e-5)
    assert (v[:, 0] > 0).all()
    still = x.clone()
    still[:, -1, 0] = still[:, -2, 0]
    assert (motion.heading(still, mask) == 0).all()  # no motion: no rotation


def test_zero_velocity_residual_is_constant_velocity_exactly():
    x, mask = _coords()
    model = DARNN(4, 5, 7, hidden=8, residual="velocity", coord_features="motion")
    with torch.no_grad():
        pred = model(x, x_mask=mask).numpy()
    cv = ConstantVelocity().predict_coords(x, mask, 7)
    seen = np.broadcast_to(mask.any(dim=1).numpy()[:, None], pred.shape[:3])
    np.testing.assert_allclose(pred[seen], cv[seen], atol=1e-5)
    assert np.isnan(cv[~seen]).all()  # a fake series: CV has no position, the network 0


def test_zero_position_residual_stands_still_at_the_last_seen_position():
    x, mask = _coords()
    model = DARNN(4, 5, 3, hidden=8, residual="position", heading_frame=True)
    with torch.no_grad():
        pred = model(x, x_mask=mask)
    last, _ = motion.last_state(x, mask)
    assert torch.allclose(pred, last.unsqueeze(1).expand_as(pred), atol=1e-5)
    assert torch.allclose(last[0, 1], x[0, -2, 1])  # gone at the last step: the one before


@pytest.mark.parametrize("residual", ["none", "position", "velocity"])
def test_motion_features_never_read_a_missing_points_fill_value(residual):
    """The fill value written where a point is missing is no position: the predictions of
    the other series do not depend on it (with residual "none" the first fed-back velocity
    was measured from it: a change of 0.14 from fill 0 to 100), by torch and by the kernel."""
    from masi_model.model import fast

    x, mask = _coords()
    torch.manual_seed(3)
    model = DARNN(4, 5, 4, hidden=8, residual=residual, coord_features="motion").eval()
    with torch.no_grad():
        for p in model.parameters():
            p.add_(0.1 * torch.randn(p.shape))
    other = torch.where(mask.unsqueeze(-1), x, torch.full_like(x, 100.0))
    for engine in ("torch", "rust"):
        a = fast.forward(model, x, mask, engine=engine)
        b = fast.forward(model, other, mask, engine=engine)
        seen = mask.any(dim=1)  # (B, n): series with a position to start from
        torch.testing.assert_close(
            a[seen.unsqueeze(1).expand(-1, 4, -1)],
            b[seen.unsqueeze(1).expand(-1, 4, -1)],
            rtol=0,
            atol=1e-5,
        )


def test_heading_frame_predictions_rotate_with_the_scene():
    torch.manual_seed(0)
    model = DARNN(4, 5, 3, hidden=8, residual="velocity", heading_frame=True)
    torch.nn.init.normal_(model.v_y.weight, std=0.3)  # a non-trivial network
    x, mask = _coords(missing=False)
    turn = torch.full((6,), 0.7)
    with torch.no_grad():
        a = motion.rotate(model(x, x_mask=mask), turn)
        b = model(motion.rotate(x, turn), x_mask=mask)
    assert torch.allclose(a, b, atol=1e-4)


def _tracks(seed, t=12, n=5):
    rng = np.random.default_rng(seed)
    return np.cumsum(rng.normal(size=(t, n, 2)), axis=0)


@pytest.mark.parametrize("variant", ["c1", "c2"])
def test_mirror_table_relabels_the_mirror_image(variant):
    tracks = _tracks(1)
    mirrored = tracks * np.array([1.0, -1.0])
    table = augment.mirror_table(variant).numpy()
    idx = masi_fast.encode_qtc_indices(tracks, variant).astype(np.int64)
    np.testing.assert_array_equal(
        table[idx], masi_fast.encode_qtc_indices(mirrored, variant).astype(np.int64)
    )
    np.testing.assert_array_equal(table[table], np.arange(len(table)))  # an involution
    imp = masi_fast.impossible_index(variant)
    assert table[imp] == imp
    sym = masi_fast.dictionary(variant)
    changed = np.flatnonzero(table != np.arange(len(table)))
    assert (np.abs(sym[changed, 2:4]).sum(axis=1) > 0).all()  # only left/right states move


def _ts_batch(seed=3, b=8, t=9, s=4):
    coords = np.stack([_tracks(seed + i, t, s) for i in range(b)])  # (B, T, S, 2)
    coords = coords - coords[:, 4:5, :1]  # relative to the ego at the last history step
    x = torch.tensor(coords[:, :5], dtype=torch.float32)
    y = torch.tensor(coords[:, 5:], dtype=torch.float32)
    labels = {
        f"y_qtc{v[1]}": torch.from_numpy(qtc_from_coords(coords[:, 4:], v, 50.0).astype(np.int64))
        for v in ("c1", "c2")
    }
    return {
        "x": x,
        "x_mask": torch.ones(b, 5, s, dtype=torch.bool),
        "y": y,
        "y_mask": torch.ones(b, 4, s, dtype=torch.bool),
        "anchor": x[:, -1].clone(),
        "anchor_mask": torch.ones(b, s, dtype=torch.bool),
        **labels,
    }


@pytest.mark.parametrize("mirror, rotate", [(True, False), (False, True), (True, True)])
def test_augmented_ts_batches_keep_labels_and_coordinates_consistent(mirror, rotate):
    batch = _ts_batch()
    out = augment.augment(
        batch, "ts", mirror=mirror, rotate=rotate, generator=torch.Generator().manual_seed(0)
    )
    coords = torch.cat([out["anchor"][:, None], out["y"]], dim=1).double().numpy()
    for v in ("c1", "c2"):
        want = qtc_from_coords(coords, v, 50.0).astype(np.int64)
        np.testing.assert_array_equal(out[f"y_qtc{v[1]}"].numpy(), want)
    moved = ~torch.isclose(out["y"], batch["y"]).all(dim=(1, 2, 3))
    assert moved.any()  # something was transformed
    dist = (out["y"] - out["y"][:, :, :1]).norm(dim=-1)
    assert torch.allclose(dist, (batch["y"] - batch["y"][:, :, :1]).norm(dim=-1), atol=1e-4)


def test_augmented_qtc_batches_use_the_mirror_table():
    g = torch.Generator().manual_seed(0)
    x = torch.randint(0, 82, (16, 5, 3), generator=g)
    y = torch.randint(0, 82, (16, 4, 3), generator=g)
    out = augment.augment({"x": x, "y": y}, "qtc4", mirror=True, rotate=True, generator=g)
    table = augment.mirror_table("c1")
    flipped = (out["x"] != x).any(dim=(1, 2)) | (out["y"] != y).any(dim=(1, 2))
    assert 0 < int(flipped.sum()) < 16
    for i in range(16):
        want = (table[x[i]], table[y[i]]) if flipped[i] else (x[i], y[i])
        assert torch.equal(out["x"][i], want[0]) and torch.equal(out["y"][i], want[1])


@pytest.mark.parametrize("variant", ["c1", "c2"])
def test_min_distance_decoding_is_the_least_expected_distance(variant):
    c = masi_fast.dictionary_size(variant)
    logits = torch.randn(40, c, generator=torch.Generator().manual_seed(1)) * 3
    got = decoding.decode(logits, "min_distance", decoding.distance_factors(variant))
    ids = np.arange(c)
    d = masi_fast.conceptual_distance(np.repeat(ids, c), np.tile(ids, c), variant)
    cost = torch.softmax(logits.double(), -1).numpy() @ d.reshape(c, c).astype(np.float64)
    np.testing.assert_array_equal(got.numpy(), cost.argmin(axis=1))


def test_min_distance_answers_zero_between_plus_and_minus():
    states = masi_fast.dictionary("c1")
    plus = masi_fast.qtc_index(np.array([1, 0, 0, 0], dtype=np.int8))
    minus = masi_fast.qtc_index(np.array([-1, 0, 0, 0], dtype=np.int8))
    zero = masi_fast.qtc_index(np.zeros(4, dtype=np.int8))
    logits = torch.full((1, len(states)), -30.0)
    logits[0, int(plus)] = logits[0, int(minus)] = math.log(0.45)
    logits[0, int(zero)] = math.log(0.1)
    got = decoding.decode(logits, "min_distance", decoding.distance_factors("c1"))
    assert int(got) == int(zero)  # expected distance 0.9, against 1.0 for "+" or "-"
    assert int(decoding.decode(logits, "argmax", None)) in (int(plus), int(minus))


def test_persistence_skip_starts_from_the_last_state():
    model = DARNN(3, 4, 5, n_classes=82, hidden=8, embedding_dim=4, persistence_skip=True)
    torch.nn.init.zeros_(model.v_y.weight)
    torch.nn.init.zeros_(model.v_y.bias)
    x = torch.randint(0, 82, (6, 4, 3), generator=torch.Generator().manual_seed(2))
    with torch.no_grad():
        pred = model.decode(model(x))
    assert torch.equal(pred, x[:, -1:].expand(-1, 5, -1))


def test_l2_loss_is_the_mean_euclidean_error():
    class Fixed(torch.nn.Module):
        def forward(self, x, **_):
            return torch.zeros(1, 2, 2, 2)

    y = torch.tensor([[[[3.0, 4.0], [0.0, 1.0]], [[0.0, 0.0], [6.0, 8.0]]]])
    batch = {"x": torch.zeros(1, 3, 2, 2), "y": y, "y_mask": torch.ones(1, 2, 2, dtype=bool)}
    spec = TrainConfig(framework="ts").spec
    total, count = loss_terms(Fixed(), batch, spec, mask_fake=True, ts_loss="l2")
    assert float(batch_loss(total, count, spec, "l2")) == pytest.approx((5 + 1 + 0 + 10) / 4)
    batch["y_mask"][0, 1, 1] = False
    total, count = loss_terms(Fixed(), batch, spec, mask_fake=True, ts_loss="l2")
    assert float(batch_loss(total, count, spec, "l2")) == pytest.approx(6 / 3)


def test_membership_term_pulls_members_to_the_right_side_of_r():
    y = torch.zeros(1, 1, 3, 2)
    y[0, 0, 1] = torch.tensor([0.5, 0.0])  # inside R = 1
    y[0, 0, 2] = torch.tensor([2.0, 0.0])  # outside
    batch = {
        "y": y,
        "y_mask": torch.ones(1, 1, 3, dtype=torch.bool),
        "x_mask": torch.ones(1, 2, 3, dtype=torch.bool),
    }
    right = y.clone().requires_grad_(True)
    wrong = y.clone()
    wrong[0, 0, 1, 0], wrong[0, 0, 2, 0] = 1.5, 0.5
    wrong.requires_grad_(True)
    good, bad = (membership_term(p, batch, 1.0, 0.2) for p in (right, wrong))
    assert float(good.detach()) < 0.1 < float(bad.detach())
    bad.backward()
    assert torch.all(wrong.grad[0, 0, 0] == 0)  # the ego is held fixed
    assert wrong.grad[0, 0, 1, 0] > 0 and wrong.grad[0, 0, 2, 0] < 0  # in / out
    gone = dict(batch, y_mask=batch["y_mask"].clone())
    gone["y_mask"][0, 0, 1] = False  # a member that vanishes counts as outside
    assert float(membership_term(right, gone, 1.0, 0.2).detach()) > float(good.detach())


def test_cosine_schedule_warms_up_and_decays_to_zero():
    cfg = TrainConfig(framework="ts", lr=0.01, epochs=4, lr_schedule="cosine")
    lrs = [learning_rate(cfg, e, b, 10) for e in range(4) for b in range(10)]
    assert lrs[0] == pytest.approx(0.001, rel=0.05) and max(lrs) <= 0.01
    assert lrs[9] > lrs[0] and lrs[-1] < 1e-4
    assert all(a >= b for a, b in zip(lrs[10:], lrs[11:]))  # decays after the warm-up
    const = TrainConfig(framework="ts", lr=0.01, epochs=4)
    assert {learning_rate(const, e, b, 10) for e in range(4) for b in range(10)} == {0.01}
    assert math.isclose(learning_rate(cfg, 3, 9, 10), 0.01 * 0.5 * (1 + math.cos(math.pi * 0.975)))


def test_options_of_the_other_kind_are_refused():
    with pytest.raises(ValueError, match="for coordinates"):
        DARNN(3, 4, 5, n_classes=82, residual="velocity")
    with pytest.raises(ValueError, match="for QTC indices"):
        DARNN(3, 4, 5, decode="min_distance")
    with pytest.raises(ValueError, match="TrainConfig.decode must be one of"):
        TrainConfig(framework="QTC-4", decode="beam")


@pytest.mark.parametrize("variant", ["c1", "c2"])
def test_factored_head_is_a_softmax_over_the_whole_dictionary(variant):
    from masi_model.model.qtc_head import FactoredHead

    head = FactoredHead(variant, 5)
    c = head.n_classes
    assert c == masi_fast.dictionary_size(variant)
    g = torch.Generator().manual_seed(3)
    scores = torch.randn(7, head.n_scores, generator=g) * 2
    target = torch.randint(0, c, (7,), generator=g)
    target[0] = c - 1  # the impossible state
    logits = head.logits(scores)
    ce = torch.nn.functional.cross_entropy(logits, target, reduction="none")
    assert torch.allclose(head.nll(scores, target), ce, atol=1e-4)
    table = head.embed(torch.arange(c))  # (C, E): one vector per state
    want = torch.softmax(logits, dim=-1) @ table
    assert torch.allclose(head.expected_embedding(scores), want, atol=1e-5)
    sym = masi_fast.dictionary(variant)
    i, j = 5, 11  # a state's vector is the sum of its symbols' vectors
    same = (sym[i] == sym[j]).sum()
    diff = table[i] - table[j]
    assert (same == sym.shape[1]) == bool(torch.allclose(diff, torch.zeros_like(diff)))


def test_factored_and_dictionary_outputs_have_the_same_interface():
    x = torch.randint(0, 730, (4, 5, 3), generator=torch.Generator().manual_seed(4))
    for output in ("dictionary", "factored"):
        model = DARNN(
            3, 5, 6, n_classes=730, hidden=8, embedding_dim=4, output=output, persistence_skip=True
        )
        with torch.no_grad():
            logits = model(x)
            probs = torch.softmax(logits, dim=-1)
        assert logits.shape == (4, 6, 3, 730)
        # the persistence skip starts near "no change": the last state is the most likely
        assert torch.equal(probs.argmax(dim=-1), x[:, -1:].expand(-1, 6, -1)), output
    assert model(x, raw=True).shape == (4, 6, 3, 19)


def test_a_series_gone_at_the_last_step_is_predicted_absent():
    from masi_model.evaluation.scoring import coords_to_labels

    batch = _ts_batch()
    batch["x_mask"][0, -1, 2] = False  # member 1 of sample 0 has left
    batch["anchor_mask"][0, 2] = False
    pred = batch["y"].double().numpy()  # a predictor that still writes positions for it
    lab = coords_to_labels(
        batch["anchor"].numpy(),
        batch["anchor_mask"].numpy(),
        pred,
        batch["x_mask"].numpy(),
        "c1",
        50.0,
    )
    assert (lab[0, :, 1] == masi_fast.impossible_index("c1")).all()
    assert (lab[0, :, 0] != masi_fast.impossible_index("c1")).all()  # the others are scored


@pytest.mark.parametrize(
    "n_classes, options",
    [
        (None, {}),
        (None, {"residual": "velocity", "coord_features": "motion", "heading_frame": True}),
        (82, {}),
        (730, {"output": "factored", "persistence_skip": True}),
    ],
)
def test_folded_decoder_without_gradients_gives_the_same_predictions(n_classes, options):
    torch.manual_seed(5)
    model = DARNN(4, 5, 6, n_classes=n_classes, hidden=8, embedding_dim=4, **options).eval()
    with torch.no_grad():
        for p in model.parameters():  # residual rules start at zero: give every weight a role
            p.add_(0.3 * torch.randn_like(p))
    if n_classes is None:
        x, extra = torch.randn(3, 5, 4, 2), {"x_mask": torch.rand(3, 5, 4) > 0.2}
    else:
        x, extra = torch.randint(0, n_classes, (3, 5, 4)), {}
    with torch.no_grad():
        folded, att = model(x, return_attention=True, **extra)
    plain, want = model(x, return_attention=True, **extra)  # gradients on: the paper's step
    assert torch.allclose(folded, plain.detach(), atol=1e-5, rtol=1e-5)
    assert torch.allclose(att["temporal"], want["temporal"].detach(), atol=1e-6)
    # and prediction does take the folded step
    model._decoder_step = None
    with torch.no_grad():
        assert torch.equal(model(x, **extra), folded)
