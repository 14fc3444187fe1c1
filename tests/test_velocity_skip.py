"""The velocity skip of the QTC frameworks: the prior a batch carries is exactly the ``cv,1`` /
``cv,2`` labels, the untrained model with the skip alone scores exactly as constant velocity,
the two engines agree, the selection's second starting point, mirroring, and bad input. On
the shipped crowds_zara01 excerpt."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

torch = pytest.importorskip("torch")

import masi_fast  # noqa: E402
from masi_model.evaluation import evaluate, predict_batch  # noqa: E402
from masi_model.evaluation.baselines import ConstantVelocity, Persistence  # noqa: E402
from masi_model.model import fast  # noqa: E402
from masi_model.model.darnn import DARNN  # noqa: E402
from masi_model.training import TrainConfig, build_model, fit  # noqa: E402
from masi_model.training.augment import augment, mirror_table  # noqa: E402
from masi_model.training.selection import start_kinds, start_model  # noqa: E402
from masi_model.windows.build import cluster_dataset  # noqa: E402
from masi_model.windows.dataset import split_rows  # noqa: E402

EXCERPT = Path(__file__).parent / "data" / "ethucy" / "crowds_zara01_excerpt.txt"
VARIANT = {"QTC-4": ("qtc4", "1"), "QTC-6": ("qtc6", "2")}


def _scene(mirror: bool = False):
    tracks = masi_fast.load_ethucy(EXCERPT).tracks.copy()
    if mirror:
        tracks[..., 1] *= -1.0
    return tracks


def _datasets(framework: str, radius: float, tracks=None, **options):
    tracks = _scene() if tracks is None else tracks
    samples = masi_fast.build_samples(tracks, radius, 8, 8, max_members=8)
    key = VARIANT[framework][0]
    qtc = cluster_dataset(key, tracks, samples, velocity_prior=True, options=options.get("qtc"))
    return qtc, cluster_dataset("ts", tracks, samples, options=options.get("qtc"))


def _by_name(entries):
    return {e["framework"]: e for e in entries}


@pytest.mark.parametrize("radius", [1.2, 3.7])
@pytest.mark.parametrize("framework", ["QTC-4", "QTC-6"])
def test_the_prior_is_the_constant_velocity_labels(framework, radius):
    from masi_model.evaluation.labels import QtcOptions

    for options in (None, QtcOptions(threshold=0.05, angle_threshold=0.1)):
        qtc, ts = _datasets(framework, radius, qtc=options)
        batch = qtc.get_batch(np.arange(len(qtc)))
        tb = ts.get_batch(np.arange(len(ts)))
        v = VARIANT[framework][1]
        got = predict_batch(
            ConstantVelocity(),
            tb,
            framework="ts",
            radius=radius,
            future=8,
            options=options or QtcOptions(),
        )
        assert batch["prior"].dtype == torch.int64
        assert np.array_equal(batch["prior"].numpy(), got.labels[f"cv,{v}"])
        assert np.array_equal(batch["y"].numpy(), tb[f"y_qtc{v}"].numpy())
        imp = masi_fast.impossible_index(f"c{v}")
        assert 0 < (batch["prior"] == imp).float().mean() < 1  # both kinds of states occur


@pytest.mark.parametrize(
    "options",
    [{}, {"output": "dictionary"}, {"decode": "argmax"}, {"persistence_skip": False}],
)
@pytest.mark.parametrize("framework", ["QTC-4", "QTC-6"])
def test_the_untrained_velocity_model_is_constant_velocity(framework, options):
    """Zero output layer, the velocity skip alone: exactly the cv labels' scores (a member
    that has just come within R is extrapolated, not ruled fake); the other starting point of
    a model with both skips is exactly persistence."""
    qtc, ts = _datasets(framework, 3.7)
    cfg = TrainConfig.recommended(framework, history=8, future=8, velocity_skip=True, **options)
    model = build_model(cfg, qtc)
    v = VARIANT[framework][1]
    cv = _by_name(evaluate(ConstantVelocity(), ts, device="cpu"))[f"cv,{v}"]
    ours = _by_name(evaluate(start_model(model, "velocity"), qtc, device="cpu"))[framework]
    assert ours["samples"] == cv["samples"] > 50
    assert ours["d_qtc_mean"] == cv["d_qtc_mean"]
    assert ours["accuracy"] == cv["accuracy"]
    if model.persistence_skip:
        assert start_kinds(model) == ("baseline", "velocity")
        base = _by_name(evaluate(start_model(model), qtc, device="cpu"))[framework]
        persist = evaluate(Persistence(), qtc, device="cpu")[0]
        assert base["d_qtc_mean"] == persist["d_qtc_mean"] != cv["d_qtc_mean"]
    else:
        assert start_kinds(model) == ("velocity",)


@pytest.mark.parametrize("output", ["factored", "dictionary"])
def test_the_engines_agree_with_the_velocity_skip(output):
    qtc, _ = _datasets("QTC-6" if output == "factored" else "QTC-4", 3.7)
    cfg = TrainConfig.recommended(
        "QTC-6" if output == "factored" else "QTC-4",
        history=8,
        future=8,
        velocity_skip=True,
        output=output,
    )
    torch.manual_seed(1)
    model = build_model(cfg, qtc)
    with torch.no_grad():  # trained-looking weights: the skips differ from their start
        model.vskip_weight.fill_(1.3)
        model.skip_weight.fill_(0.7)
    batch = qtc.get_batch(np.arange(min(len(qtc), 40)))
    with fast.using("torch"):
        a = fast.forward(model, batch["x"], raw=True, prior=batch["prior"])
    with fast.using("rust"):
        b = fast.forward(model, batch["x"], raw=True, prior=batch["prior"])
    assert a.shape == b.shape == (len(batch["x"]), 8, model.n_series, model.out_per_series)
    assert float((a - b).abs().max()) < 1e-4
    # the prior matters: another prior gives other outputs
    with fast.using("rust"):
        c = fast.forward(model, batch["x"], raw=True, prior=torch.zeros_like(batch["prior"]))
    assert float((b - c).abs().max()) > 0.1


@pytest.mark.parametrize("skips", [(True, False), (False, True), (True, True), (False, False)])
@pytest.mark.parametrize("output", ["factored", "dictionary"])
def test_the_kernels_skips_are_torchs_bit_for_bit(output, skips):
    from masi_model.model.skips import skip_rows, skip_scores

    persistence, velocity = skips
    n_classes = 730 if output == "factored" else 82
    torch.manual_seed(3)
    model = DARNN(
        8,
        8,
        6,
        n_classes=n_classes,
        hidden=16,
        output=output,
        persistence_skip=persistence,
        velocity_skip=velocity,
    )
    with torch.no_grad():  # weights away from their start, "impossible" its own
        for name in ("skip_weight", "skip_impossible", "vskip_weight", "vskip_impossible"):
            if getattr(model, name, None) is not None:
                getattr(model, name).mul_(torch.rand(()) + 0.5)
    rng = np.random.default_rng(0)
    last = rng.integers(0, n_classes, (5, 8))
    prior = rng.integers(0, n_classes, (5, 6, 8))
    with torch.no_grad():
        want = skip_scores(model, torch.from_numpy(last), torch.from_numpy(prior))
    parts = skip_rows(model, last, prior)
    if want is None:
        assert parts is None
        return
    # what the kernel adds at step t: the parts' rows at min(t, S - 1), two summed first
    rows = [np.take(t, s, axis=0) for t, s in parts]
    assert all(r.dtype == np.float32 for r in rows)
    got = rows[0] if len(rows) == 1 else rows[0] + rows[1]
    assert got.shape == tuple(want.shape)
    assert np.array_equal(got, want.numpy())
    # and the kernel fed those rows predicts as torch does
    feats = torch.from_numpy(rng.integers(0, n_classes, (5, 8, 8)))
    kernel = fast.forward(model, feats, engine="rust", raw=True, prior=torch.from_numpy(prior))
    with torch.no_grad():
        ref = fast.forward(model, feats, engine="torch", raw=True, prior=torch.from_numpy(prior))
    np.testing.assert_allclose(kernel.numpy(), ref.numpy(), atol=2e-5, rtol=1e-5)
    # the kernel reads a table where it lies; one that is not contiguous gives the same bits
    k, emb, used = fast._qtc_inputs(model, feats, torch.from_numpy(prior))
    strided = [(np.asfortranarray(t), s) for t, s in used]
    assert not strided[0][0].flags.c_contiguous
    direct = k.forward(emb, model.future, skip_rows=used)
    assert np.array_equal(direct, kernel.numpy())
    assert np.array_equal(k.forward(emb, model.future, skip_rows=strided), direct)
    if velocity:
        with pytest.raises(ValueError, match="prior"):
            skip_rows(model, last, None)


def test_mirroring_a_batch_mirrors_its_prior():
    """The mirror augmentation relabels the prior as it relabels x and y: a mirrored batch
    equals the batch of the mirrored scene."""
    qtc, _ = _datasets("QTC-6", 3.7)
    mirrored, _ = _datasets("QTC-6", 3.7, tracks=_scene(mirror=True))
    idx = np.arange(len(qtc))
    batch = qtc.get_batch(idx)
    flipped = augment(
        {**batch}, "qtc6", mirror=True, rotate=False, generator=torch.Generator().manual_seed(0)
    )
    want = mirrored.get_batch(idx)
    table = mirror_table("c2")
    assert torch.equal(table[batch["prior"]], want["prior"])
    # which samples the augmentation flipped: those whose x became the mirrored scene's
    flip = torch.eq(flipped["x"], want["x"]).all(dim=(1, 2)) & ~torch.eq(
        flipped["x"], batch["x"]
    ).all(dim=(1, 2))
    same = torch.eq(flipped["x"], batch["x"]).all(dim=(1, 2))
    assert 0.2 < flip.float().mean() < 0.8 and bool((flip | same).all())
    for key in ("x", "y", "prior"):  # every flipped sample whole, every other one untouched
        assert torch.equal(flipped[key][flip], want[key][flip]), key
        assert torch.equal(flipped[key][~flip], batch[key][~flip]), key


def test_the_selection_never_keeps_a_model_worse_than_both_baselines(tmp_path):
    """With both skips the starting point is the better baseline on validation (persistence,
    or the QTC states of constant velocity where they beat it by the margin), and the kept
    model is never worse than it there."""
    tracks = _scene()
    samples = masi_fast.build_samples(tracks, 3.7, 8, 8, max_members=8)
    rows = split_rows(samples, "chronological", (0.6, 0.2, 0.2), seed=0, n_steps=len(tracks))
    train, val, _ = (
        cluster_dataset("qtc4", tracks, samples, rows=r, velocity_prior=True) for r in rows
    )
    cfg = TrainConfig.recommended(
        "QTC-4",
        history=8,
        future=8,
        velocity_skip=True,
        epochs=2,
        batch_size=64,
        progress=False,
        num_threads=1,
    )
    res = fit(cfg, train, val, tmp_path / "run")
    import json

    summary = json.loads((tmp_path / "run" / "train_metrics.json").read_text())["summary"]
    assert summary["start"] == "velocity"  # which untrained model the epochs had to beat
    ck = torch.load(tmp_path / "run" / "checkpoints" / "last.pt", weights_only=True)
    assert ck["start"] == "velocity"  # and a resumed run knows it
    persist = evaluate(Persistence(), val, device="cpu")[0]["d_qtc_mean"]
    velocity = _by_name(evaluate(start_model(res.model, "velocity"), val, device="cpu"))
    start = res.start_scores["QTC-4 d_qtc_mean"]
    # at R = 3.7 m constant velocity's states are far better than persistence's here: they
    # are the starting point, and the kept model is at or below them
    assert velocity["QTC-4"]["d_qtc_mean"] < 0.5 * persist
    assert start == pytest.approx(velocity["QTC-4"]["d_qtc_mean"], rel=1e-12)
    assert res.kept in ("velocity", "trained")
    assert res.best_scores["QTC-4 d_qtc_mean"] <= start


def test_a_config_file_keeps_a_shipped_name_and_old_checkpoints_resume(tmp_path):
    """``train.init = "pretrained:..."`` in a TOML file is a name, not a path relative to the
    file; a checkpoint written before ``velocity_skip`` existed resumes as velocity_skip off."""
    from masi_model import config

    path = tmp_path / "run.toml"
    path.write_text('[train]\ninit = "pretrained:ethucy"\n')
    assert config.load(path).train.init == "pretrained:ethucy"
    cfg = TrainConfig.recommended("QTC-4")
    old = {k: v for k, v in cfg.to_dict().items() if k != "velocity_skip"}
    assert cfg.resume_differences(old) == []
    on = TrainConfig.recommended("QTC-4", velocity_skip=True)
    assert on.resume_differences(old) == ["velocity_skip"]


def test_bad_input_names_the_prior():
    qtc, _ = _datasets("QTC-4", 1.2)
    model = DARNN(8, 8, 8, n_classes=82, hidden=8, embedding_dim=4, velocity_skip=True)
    x = qtc.get_batch(np.arange(4))["x"]
    with pytest.raises(ValueError, match="prior"):
        model(x)
    with pytest.raises(ValueError, match="prior must be integer QTC states of shape"):
        model(x, prior=torch.zeros(4, 7, 8, dtype=torch.int64))
    with pytest.raises(ValueError, match="prior must be integer"):
        model(x, prior=torch.zeros(4, 8, 8))
    # an index outside the dictionary, by either engine (torch would wrap a negative one)
    for engine in ("torch", "rust"):
        for bad in (-1, 82):
            prior = torch.zeros(4, 8, 8, dtype=torch.int64)
            prior[0, 0, 0] = bad
            with pytest.raises(ValueError, match=r"prior must hold QTC indices in \[0, 82\)"):
                fast.forward(model, x, engine=engine, prior=prior)
            with pytest.raises(ValueError, match=r"x must hold QTC indices in \[0, 82\)"):
                fast.forward(model, torch.full_like(x, bad), engine=engine, prior=prior * 0)
    with pytest.raises(ValueError, match="QTC indices"):
        DARNN(8, 8, 8, hidden=8, velocity_skip=True)
    tracks = _scene()
    samples = masi_fast.build_samples(tracks, 1.2, 8, 8, max_members=8)
    with pytest.raises(ValueError, match="velocity_prior is for the QTC"):
        cluster_dataset("ts", tracks, samples, velocity_prior=True)
    plain = cluster_dataset("qtc4", tracks, samples)
    cfg = TrainConfig.recommended("QTC-4", history=8, future=8, velocity_skip=True)
    with pytest.raises(ValueError, match="velocity_prior=True"):
        build_model(cfg, plain)


def test_velocity_prior_refuses_what_the_old_route_refused():
    from masi_model.evaluation.baselines import velocity_prior

    windows = np.zeros((2, 4, 3, 2))
    with pytest.raises(ValueError, match="variant must be 'c1' or 'c2'"):
        velocity_prior(windows, 3, 2, "b", 1.2)
    with pytest.raises(TypeError, match="options must be a QtcOptions"):
        velocity_prior(windows, 3, 2, "c1", 1.2, {"threshold": 0.1})
