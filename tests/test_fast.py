"""The Rust prediction path of the DA-RNN (masi_model.model.fast) against the torch path:
every model option, metre-scale inputs with missing points, trained weights, the batch
predictions the evaluation and the stream use, the engine switch and bad input."""

from __future__ import annotations

import contextlib
import copy
import itertools
import subprocess
import sys

import numpy as np
import pytest
import torch
from hypothesis import given, settings
from hypothesis import strategies as st

import masi_fast
from masi_model.evaluation.scoring import predict_batch
from masi_model.model import DARNN, fast

pytestmark = pytest.mark.usefixtures("one_torch_thread")

TOL_M = 1e-5  # coordinates: the bound
COORD_OPTIONS = list(
    itertools.product(("none", "position", "velocity"), ("position", "motion"), (False, True))
)
QTC_OPTIONS = list(
    itertools.product(
        (82, 730), ("dictionary", "factored"), (False, True), ("argmax", "min_distance")
    )
)


@pytest.fixture(autouse=True)
def _seeded():
    torch.manual_seed(0)  # the layers' initialisation: tests do not depend on their order


def _perturbed(model: DARNN, seed: int, scale: float = 0.03) -> DARNN:
    """Weights moved off their start (the residual rules' output layer starts at zero), by
    little enough that predicted people stay within metres of the scene (f32 rounding of
    positions tens of metres away alone exceeds 1e-5 m after 48 steps)."""
    g = torch.Generator().manual_seed(seed)
    with torch.no_grad():
        for p in model.parameters():
            p.add_(scale * torch.randn(p.shape, generator=g))
    return model.eval()


def _walks(b: int, history: int, n: int, seed: int) -> tuple[torch.Tensor, torch.Tensor]:
    """People within a cluster's few metres walking at ~1 m/s at 15 Hz, relative to the ego's
    last position, with missing points (fill value 0, as ClusterDataset writes) and some
    standing still."""
    g = torch.Generator().manual_seed(seed)
    start = 2.0 * torch.randn(b, 1, n, 2, generator=g)
    step = 0.05 * torch.randn(b, 1, n, 2, generator=g) * (torch.rand(b, 1, n, 1, generator=g) > 0.2)
    x = start + step * torch.arange(history).view(1, -1, 1, 1)
    x = x - x[:, -1:, :1]  # relative to the ego's last position
    mask = torch.rand(b, history, n, generator=g) > 0.15
    mask[:, -1, 0] = True
    return torch.where(mask[..., None], x, torch.zeros_like(x)), mask


def _f64_error(model: DARNN, x: torch.Tensor, mask: torch.Tensor, got: torch.Tensor) -> float:
    """Largest distance of ``got`` from the same network in float64 (the exact answer, for
    f32's purposes)."""
    exact = copy.deepcopy(model).double()(x.double(), x_mask=mask).detach()
    return (got.double() - exact).abs().max().item()


@pytest.mark.parametrize("residual,features,heading", COORD_OPTIONS)
def test_coordinates_equal_the_torch_path(residual, features, heading):
    """Within 1e-5 m of torch, or (where positions are integrated over 48 steps in f32,
    whose rounding alone moves them by more) as close to torch as torch is to the float64
    answer, and no farther from that answer than torch."""
    model = _perturbed(
        DARNN(
            9, 5, 48, hidden=32, residual=residual, coord_features=features, heading_frame=heading
        ),
        seed=1,
    )
    x, mask = _walks(40, 5, 9, seed=2)
    want = fast.forward(model, x, mask, engine="torch")
    got = fast.forward(model, x, mask, engine="rust")
    assert got.shape == want.shape == (40, 48, 9, 2)
    assert torch.isfinite(got).all()
    torch_err = _f64_error(model, x, mask, want)
    assert (got - want).abs().max().item() <= max(TOL_M, 2 * torch_err)
    assert _f64_error(model, x, mask, got) <= max(TOL_M, 1.5 * torch_err)
    # the torch path is the training path without gradients (the paper's decoder)
    with torch.enable_grad():
        train_path = model(x, x_mask=mask).detach()
    assert (want - train_path).abs().max().item() <= max(TOL_M, 2 * torch_err)


@pytest.mark.parametrize("classes,output,skip,decode", QTC_OPTIONS)
@pytest.mark.parametrize("embedding", [8, 16])  # 16: the kernel folds the factored feedback
def test_qtc_logits_and_states_equal_the_torch_path(classes, output, skip, decode, embedding):
    model = _perturbed(
        DARNN(
            8,
            6,
            20,
            n_classes=classes,
            hidden=24,
            embedding_dim=embedding,
            output=output,
            persistence_skip=skip,
            decode=decode,
        ),
        seed=3,
    )
    g = torch.Generator().manual_seed(4)
    x = torch.randint(0, classes, (30, 6, 8), generator=g)
    x[:5] = classes - 1  # fake series: impossible over the whole history
    want = fast.forward(model, x, engine="torch")
    got = fast.forward(model, x, engine="rust")
    assert got.shape == want.shape == (30, 20, 8, classes)
    assert (got - want).abs().max().item() < 1e-4
    _same_states_but_near_ties(model, got, want)


def _factored(b: int, n: int, history: int, future: int, seed: int, **options):
    """A perturbed F^QTC-6 (factored output, hidden 16, embedding 8) with ``options``, random
    states x (b, history, n) and a prior (b, future, n)."""
    model = _perturbed(
        DARNN(
            n,
            history,
            future,
            n_classes=730,
            hidden=16,
            embedding_dim=8,
            output="factored",
            **options,
        ),
        seed=seed,
    )
    g = torch.Generator().manual_seed(seed + 1)
    x = torch.randint(0, 730, (b, history, n), generator=g)
    return model, x, torch.randint(0, 730, (b, future, n), generator=g)


@pytest.mark.parametrize("decode", ["argmax", "min_distance"])
@pytest.mark.parametrize("velocity", [False, True])
def test_decoding_in_the_kernels_call_equals_decoding_after_it(decode, velocity):
    """fast.forward_decoded (the kernel decodes each chunk on its thread) gives the scores of
    fast.forward(raw=True) and the states and log-probabilities of fast.decode_factored,
    bit for bit, over several chunks of samples."""
    model, x, prior = _factored(37, 8, 6, 12, seed=5, velocity_skip=velocity, decode=decode)
    prior = prior if velocity else None
    scores, states, log_p = fast.forward_decoded(model, x, prior)
    want = fast.forward(model, x, engine="rust", raw=True, prior=prior)
    want_states, want_lp = fast.decode_factored(want, decode)
    assert torch.equal(scores, want) and torch.equal(states, want_states)
    assert torch.equal(log_p, want_lp) and states.shape == (37, 12, 8)
    with pytest.raises(ValueError, match="QTC indices"):
        fast.forward_decoded(model, x - 1, prior)


def _same_states_but_near_ties(model: DARNN, got: torch.Tensor, want: torch.Tensor) -> None:
    """The decoded states agree, except (at most 1 in 1,000) where torch's own decision is a
    near tie: a float difference of 1e-6 in the logits decides it either way."""
    a, b = model.decode(got), model.decode(want)
    differ = a != b
    assert differ.float().mean().item() <= 1e-3
    if not differ.any():
        return
    if model.decode_rule == "argmax":
        score = want.log_softmax(-1)
    else:
        m, f = (t.double() for t in model._factors)
        score = -(want.double().softmax(-1) @ m) @ f  # minus the expected d_QTC
    pick = lambda s: score.gather(-1, s[..., None])[..., 0]  # noqa: E731
    assert (pick(b) - pick(a))[differ].abs().max().item() < 1e-4


@settings(max_examples=25, deadline=None)
@given(
    b=st.integers(1, 9),
    n=st.integers(1, 5),
    history=st.integers(2, 6),
    future=st.integers(1, 7),
    hidden=st.integers(1, 20),
    option=st.sampled_from(COORD_OPTIONS),
    seed=st.integers(0, 2**16),
)
def test_random_sizes_equal_the_torch_path(b, n, history, future, hidden, option, seed):
    residual, features, heading = option
    with pytest.warns(UserWarning) if n == 1 else contextlib.nullcontext():
        model = DARNN(
            n,
            history,
            future,
            hidden=hidden,
            residual=residual,
            coord_features=features,
            heading_frame=heading,
        )
    _perturbed(model, seed)
    x, mask = _walks(b, history, n, seed + 1)
    got = fast.forward(model, x, mask, engine="rust")
    want = fast.forward(model, x, mask, engine="torch")
    assert got.shape == want.shape == (b, future, n, 2)
    bound = max(TOL_M, 2 * _f64_error(model, x, mask, want))
    assert (got - want).abs().max().item() <= bound
    # an empty batch (the torch path's folded decoder cannot reshape one)
    assert fast.forward(model, x[:0], mask[:0], engine="rust").shape == (0, future, n, 2)


def test_a_sample_alone_equals_it_in_a_batch_bit_for_bit():
    """The kernel's arithmetic per sample never depends on the others in its batch: the
    stream, which predicts the egos of one frame, and the evaluation, which predicts batches
    of windows, give a window the same numbers."""
    model = _perturbed(
        DARNN(
            9, 5, 24, hidden=16, residual="velocity", coord_features="motion", heading_frame=True
        ),
        seed=5,
    )
    x, mask = _walks(23, 5, 9, seed=6)
    all_ = fast.forward(model, x, mask, engine="rust")
    for i in (0, 7, 22):
        one = fast.forward(model, x[i : i + 1], mask[i : i + 1], engine="rust")
        assert torch.equal(one[0], all_[i])


def test_changed_weights_are_exported_again():
    model = _perturbed(DARNN(3, 4, 5, hidden=8, residual="velocity"), seed=7)
    x, mask = _walks(4, 4, 3, seed=8)
    before = fast.forward(model, x, mask, engine="rust")
    with torch.no_grad():
        model.v_y.weight.mul_(2.0)  # in place: torch's version counter moves
    after = fast.forward(model, x, mask, engine="rust")
    assert not torch.equal(before, after)
    assert (after - fast.forward(model, x, mask, engine="torch")).abs().max() < TOL_M
    model.load_state_dict({k: v.clone() * 0.5 for k, v in model.state_dict().items()})
    assert (fast.forward(model, x, mask, engine="rust") - model(x, x_mask=mask)).abs().max() < TOL_M
    # a parameter, then a whole submodule, replaced by a new object: exported again too
    with torch.no_grad():
        model.v_y.weight = torch.nn.Parameter(model.v_y.weight * 3.0)
        assert (fast.forward(model, x, mask, "rust") - model(x, x_mask=mask)).abs().max() < TOL_M
        torch.manual_seed(9)
        model.v_y = torch.nn.Linear(model.v_y.in_features, model.v_y.out_features)
        assert (fast.forward(model, x, mask, "rust") - model(x, x_mask=mask)).abs().max() < TOL_M


def test_changed_skip_weights_make_the_skip_tables_again():
    """The QTC skips' tables are kept beside the exported kernel: a skip weight changed in
    place (or both skips' weights) reaches the kernel's next call."""
    model, x, prior = _factored(7, 4, 5, 6, seed=3, persistence_skip=True, velocity_skip=True)
    before = fast.forward(model, x, engine="rust", raw=True, prior=prior)
    for name in ("skip_weight", "vskip_weight"):
        with torch.no_grad():
            getattr(model, name).mul_(1.5)
        got = fast.forward(model, x, engine="rust", raw=True, prior=prior)
        want = fast.forward(model, x, engine="torch", raw=True, prior=prior)
        assert not torch.equal(got, before) and (got - want).abs().max().item() < 1e-4
        before = got


@pytest.mark.parametrize("output", ["factored", "dictionary"])
def test_embedding_table_is_the_models_embedding(output):
    """The kernel's inputs are rows of a table of every state's embedding, made once per
    export: the values ``DARNN._embed`` gives the history, bit for bit, and made again when
    the embedding changes in place."""
    classes = 730 if output == "factored" else 82
    model = _perturbed(
        DARNN(4, 5, 3, n_classes=classes, hidden=16, embedding_dim=8, output=output), seed=4
    )
    x = torch.randint(0, classes, (300, 5, 4), generator=torch.Generator().manual_seed(5))
    for _ in range(2):
        _, feats, _ = fast._qtc_inputs(model, x, None)
        with torch.no_grad():
            want = model._embed(x).numpy()
        assert feats.dtype == np.float32 and np.array_equal(feats, want)
        table = model.head.vectors if output == "factored" else model.embedding.weight
        with torch.no_grad():
            table.mul_(-1.5)
    got = fast.forward(model, x, engine="rust", raw=True)
    want = fast.forward(model, x, engine="torch", raw=True)
    assert (got - want).abs().max().item() < 1e-4


def _dataset(framework: str):
    from masi_model.windows.dataset import ClusterDataset

    rng = np.random.default_rng(0)
    t, n = 60, 7
    tracks = np.cumsum(rng.normal(0, 0.08, (t, n, 2)), axis=0) + rng.uniform(0, 4, (1, n, 2))
    tracks[rng.random((t, n)) < 0.05] = np.nan
    history = 5 if framework == "ts" else 6
    samples = masi_fast.build_samples(tracks, 3.7, history, 12, max_members=4)
    return ClusterDataset(tracks, samples, framework)


@pytest.mark.parametrize("framework", ["ts", "qtc4", "qtc6"])
def test_batch_predictions_equal_the_torch_path(framework):
    """What the evaluation and the stream compute: predict_batch's labels (and coordinates)."""
    ds = _dataset(framework)
    batch = ds.get_batch(np.arange(len(ds)))
    if framework == "ts":
        model = DARNN(
            5, 5, 12, hidden=16, residual="velocity", coord_features="motion", heading_frame=True
        )
    else:
        classes = 82 if framework == "qtc4" else 730
        model = DARNN(
            4,
            6,
            12,
            n_classes=classes,
            hidden=16,
            embedding_dim=8,
            output="factored",
            persistence_skip=True,
            decode="min_distance",
        )
    _perturbed(model, seed=9)
    args = {"framework": framework, "radius": 3.7, "future": 12, "with_probs": True}
    want = predict_batch(model, batch, engine="torch", **args)
    got = predict_batch(model, batch, engine="rust", **args)
    assert len(ds) > 50 and set(got.labels) == set(want.labels)
    for name in want.labels:
        # labels of coordinates flip only where a QTC comparison is within float noise of 0
        same = got.labels[name] == want.labels[name]
        assert same.mean() >= 0.999, name
    if framework == "ts":
        assert np.abs(got.coords - want.coords).max() < TOL_M
    else:
        assert np.abs(got.probs - want.probs).max() < 1e-5


def test_trained_demo_models_equal_the_torch_path(quick_demo):
    """Every trained model of a ``masi demo --quick`` run, on its own test windows."""
    from conftest import trained_models
    from masi_model.frameworks import get_framework

    checked = 0
    for exp, model, batch in trained_models(quick_demo, 200):
        key = get_framework(exp.framework).key
        args = {"framework": key, "radius": exp.radius, "future": model.future}
        if model.categorical:
            x, prior = batch["x"], batch.get("prior")
            got, want = (fast.forward(model, x, engine=e, prior=prior) for e in ("rust", "torch"))
            assert (got - want).abs().max().item() < 1e-4
            _same_states_but_near_ties(model, got, want)
        else:
            want = predict_batch(model, batch, engine="torch", **args)
            got = predict_batch(model, batch, engine="rust", **args)
            assert np.abs(got.coords - want.coords).max() < TOL_M
            # labels of coordinates flip where a member's predicted step is within float noise
            # of 0 (a standing member's position turned into the heading frame and back moves
            # by one ulp, by a different ulp in each path); 0.2 % of them on this run
            for name in want.labels:
                assert (got.labels[name] == want.labels[name]).mean() >= 0.995, name
        checked += 1
    assert checked >= 6


def test_engine_switch_and_refusals():
    model = DARNN(3, 4, 5, hidden=8)
    x, mask = _walks(2, 4, 3, seed=10)
    with pytest.raises(ValueError, match="engine must be one of"):
        fast.forward(model, x, mask, engine="onnx")
    with pytest.raises(ValueError, match="engine must be one of"):
        fast.set_engine("fast")
    assert fast.uses_kernel(model, x) and not fast.uses_kernel(model, x, "torch")
    with fast.using("torch"):
        assert fast.current_engine() == "torch" and not fast.uses_kernel(model, x)
    assert fast.current_engine() == "auto"
    double = DARNN(3, 4, 5, hidden=8).double()
    assert not fast.uses_kernel(double, x.double())  # auto falls back to torch
    with pytest.raises(ValueError, match="not float32"):
        fast.forward(double, x.double(), mask, engine="rust")
    with pytest.raises(ValueError, match="x must have shape"):
        fast.forward(model, x[:, :3], mask[:, :3], engine="rust")


def test_kernel_refuses_bad_arrays_with_python_errors():
    model = DARNN(3, 4, 5, hidden=8, residual="velocity")
    kernel = fast.kernel_of(model)
    good = np.zeros((2, 4, 3, 2), np.float32)
    with pytest.raises(masi_fast.ShapeError, match="x must have shape"):
        kernel.forward_coords(good[:, :3], np.ones((2, 3, 3), bool), 5)
    with pytest.raises(
        masi_fast.DTypeError, match="x must be a 4-D float32 array, got dtype float64"
    ):
        kernel.forward_coords(good.astype(np.float64), np.ones((2, 4, 3), bool), 5)
    with pytest.raises(masi_fast.DTypeError, match="mask must be a 3-D bool array, got dtype int8"):
        kernel.forward_coords(good, np.ones((2, 4, 3), np.int8), 5)
    with pytest.raises(masi_fast.DTypeError, match="x must be a 4-D numpy float32 array, got list"):
        kernel.forward_coords([0.0], np.ones((2, 4, 3), bool), 5)
    with pytest.raises(ValueError, match="future must be a whole number >= 1, got -2"):
        kernel.forward_coords(good, np.ones((2, 4, 3), bool), -2)
    with pytest.raises(masi_fast.DTypeError, match="start must be a 3-D float32"):
        kernel.forward(good, 5, start=np.zeros((2, 3, 2)), velocity=np.zeros((2, 3, 2), np.float32))
    with pytest.raises(
        masi_fast.ShapeError, match="velocity must be a 3-D float32 array, got shape"
    ):
        kernel.forward(good, 5, start=good[:, 0], velocity=good[:, 0, 0])
    with pytest.raises(masi_fast.DTypeError, match="feats must be a 4-D float32"):
        kernel.forward(good.astype(np.float16), 5)
    states = np.zeros((2, 5, 3), np.int32)
    with pytest.raises(masi_fast.DTypeError, match="skip_rows states must be a 3-D int64 array"):
        kernel.forward(good, 5, skip_rows=[(np.zeros((3, 2), np.float32), states)])
    with pytest.raises(masi_fast.DTypeError, match="scores must be a 2-D float32"):
        masi_fast._masi_fast.decode_factored(np.zeros((2, 19)), "argmax")
    with pytest.raises(ValueError, match="future must be >= 1"):
        kernel.forward_coords(good, np.ones((2, 4, 3), bool), 0)
    with pytest.raises(ValueError, match="need start and velocity"):
        kernel.forward(np.zeros((2, 4, 3, 2), np.float32), 5)
    weights = fast.export_weights(model)
    weights["dec_hh"] = weights["dec_hh"][:, :-1].copy()
    with pytest.raises(masi_fast.ShapeError, match="dec_hh must have shape"):
        masi_fast._masi_fast.DarnnKernel(weights, 4, 3, "coords", residual="velocity")
    weights["dec_hh"] = weights["dec_hh"].astype(np.float64)
    with pytest.raises(masi_fast.DTypeError, match='weights\\["dec_hh"\\] must be a 2-D float32'):
        masi_fast._masi_fast.DarnnKernel(weights, 4, 3, "coords", residual="velocity")
    del weights["dec_hh"]
    with pytest.raises(ValueError, match='no "dec_hh" entry'):
        masi_fast._masi_fast.DarnnKernel(weights, 4, 3, "coords")
    with pytest.raises(ValueError, match="residual must be"):
        masi_fast._masi_fast.DarnnKernel(fast.export_weights(model), 4, 3, "coords", residual="x")
    # attention sizes of 0 (no model makes them): nothing bounded the history a chunk copies
    for name, width in (("u_e", 4), ("u_d", 8)):
        w = fast.export_weights(model)
        w[name] = np.zeros((width * (2 if name == "u_e" else 1), 0), np.float32)
        w[name + "_bias"] = np.zeros(0, np.float32)
        w["w_e" if name == "u_e" else "w_d"] = np.zeros((16, 0), np.float32)
        w["v_e" if name == "u_e" else "v_d"] = np.zeros(0, np.float32)
        with pytest.raises(masi_fast.ShapeError, match="attention sizes must be >= 1"):
            masi_fast._masi_fast.DarnnKernel(w, 4, 3, "coords", residual="velocity")


def test_kernel_counts_and_outputs_too_large_are_python_errors():
    """Counts past 64 bits, negative or not ints are refused naming the argument (PyO3 gave an
    OverflowError naming nothing); an empty batch whose output shape numpy cannot make is a
    MemoryError (numpy's refusal reached the binding as a NULL array: a segfault); skip_rows
    that are not pairs are refused naming skip_rows."""
    model = DARNN(3, 4, 5, hidden=8, residual="velocity")
    kernel = fast.kernel_of(model)
    empty, mask = np.zeros((0, 4, 3, 2), np.float32), np.zeros((0, 4, 3), bool)
    for future, error, told in (
        (2**63, ValueError, "future must be a whole number >= 1, got 9223372036854775808"),
        (-(2**70), ValueError, "future must be a whole number >= 1"),
        (True, TypeError, "future must be an int, got bool"),
        (3.0, TypeError, "future must be an int, got float"),
    ):
        with pytest.raises(error, match=told):
            kernel.forward_coords(empty, mask, future)
    assert kernel.forward_coords(empty, mask, 7).shape == (0, 7, 3, 2)
    weights = fast.export_weights(model)
    for history, n_series, told in (
        (-1, 3, "history must be a whole number >= 1, got -1"),
        (2**63 + 4, 3, "history must be a whole number >= 1"),
        (4, -1, "n_series must be a whole number >= 1, got -1"),
    ):
        with pytest.raises(ValueError, match=told):
            masi_fast._masi_fast.DarnnKernel(weights, history, n_series, "coords", "velocity")
    # history x 5 motion features past 64 bits: once wrapped to a size that could match u_e
    motion = fast.export_weights(DARNN(3, 4, 5, hidden=8, coord_features="motion"))
    with pytest.raises(masi_fast.ShapeError, match="history 4611686018427387904 is longer"):
        masi_fast._masi_fast.DarnnKernel(motion, 2**62, 3, "coords", motion=True)
    qtc = fast.kernel_of(DARNN(3, 4, 5, n_classes=730, hidden=8, output="factored"))
    for skip_rows in ([(np.zeros((730, 19), np.float32),)], np.zeros((1, 2)), "ab", 5):
        with pytest.raises(TypeError, match="skip_rows must be a list of .table, states. pairs"):
            qtc.forward(np.zeros((1, 4, 3, 32), np.float32), 3, skip_rows=skip_rows)
    # in a child process: the build before this one crashed the interpreter here
    code = (
        "import numpy as np; from masi_model.model import DARNN, fast\n"
        "k = fast.kernel_of(DARNN(3, 4, 5, hidden=8, residual='velocity'))\n"
        "x, m = np.zeros((0, 4, 3, 2), np.float32), np.zeros((0, 4, 3), bool)\n"
        "for future in (2**58, 2**60):\n"
        "    try:\n"
        "        k.forward_coords(x, m, future)\n"
        "    except MemoryError as e:\n"
        "        print(e)\n"
    )
    run = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert run.returncode == 0, run.stderr[-2000:]
    assert run.stdout.count("steps: the predictions: an array of shape (0, ") == 2, run.stdout


def test_cli_engine_switch(tmp_path, quick_demo, capsys):
    """``--engine torch`` and the default give the same stream answers (up to float noise in
    the coordinates); an unknown engine is refused by the parser."""
    import io
    import json
    import sys

    from masi_model.cli import main

    frames = "".join(
        json.dumps(
            {
                "t": i / 15,
                "agents": [
                    {"id": a, "x": 1.0 + 0.05 * i + a, "y": 2.0 - 0.3 * a} for a in range(4)
                ],
            }
        )
        + "\n"
        for i in range(12)
    )
    answers = {}
    for engine in ("torch", "rust"):
        old = sys.stdin
        sys.stdin = io.StringIO(frames)
        try:
            assert main(["stream", "--model", str(quick_demo), "--engine", engine]) == 0
        finally:
            sys.stdin = old
            fast.set_engine("auto")
        answers[engine] = [json.loads(line) for line in capsys.readouterr().out.splitlines()]
    assert len(answers["rust"]) == len(answers["torch"]) == 12
    last_r, last_t = answers["rust"][-1]["egos"], answers["torch"][-1]["egos"]
    assert last_r and [e["id"] for e in last_r] == [e["id"] for e in last_t]
    for a, b in zip(last_r, last_t):
        np.testing.assert_allclose(
            np.array(a["coords"], float), np.array(b["coords"], float), atol=2e-3
        )  # rounded to the millimetre in the JSON
    with pytest.raises(SystemExit):
        main(["stream", "--model", str(quick_demo), "--engine", "onnx"])


@settings(max_examples=30, deadline=None)
@given(
    variant=st.sampled_from(["c1", "c2"]),
    rule=st.sampled_from(["argmax", "min_distance"]),
    rows=st.integers(0, 1000),  # up to 5,000 rows: past one block of rayon's split (2,048)
    spread=st.floats(0.1, 8.0),
    seed=st.integers(0, 2**16),
)
def test_rust_factored_decoding_equals_the_torch_one(variant, rule, rows, spread, seed):
    """masi_fast's decoding of the factored output against FactoredHead.decode (itself tested
    against the decoding over all C logits): the same states but at near-ties, the same
    log-probabilities; with ties on purpose (equal scores) the same lower-index choice."""
    from masi_model.model.qtc_head import FactoredHead

    head = FactoredHead(variant, 4)
    g = torch.Generator().manual_seed(seed)
    scores = spread * torch.randn(rows, 5, head.n_scores, generator=g)
    scores[: rows // 4, :, :3] = 0.5  # exact ties between a symbol's values
    want, want_lp = head.decode(scores, rule)
    got, got_lp = fast.decode_factored(scores, rule)
    assert got.shape == want.shape == (rows, 5) and got.dtype == torch.int64
    differ = got != want
    assert differ.float().mean().item() <= 1e-3 if rows else True
    if rows:
        assert (got_lp - want_lp)[~differ].abs().max().item() < 1e-4
    # the logits route agrees where the two are not at a near-tie
    logits = head.logits(scores)
    full = logits.argmax(-1) if rule == "argmax" else None
    if full is not None and rows:
        margin = logits.topk(2, dim=-1).values
        clear = (margin[..., 0] - margin[..., 1]) > 1e-4
        assert torch.equal(got[clear], full[clear])


def test_rust_factored_decoding_refuses_bad_scores():
    with pytest.raises(masi_fast.ShapeError, match="3m \\+ 1 columns"):
        masi_fast._masi_fast.decode_factored(np.zeros((3, 5), np.float32), "argmax")
    with pytest.raises(ValueError, match="rule must be"):
        masi_fast._masi_fast.decode_factored(np.zeros((3, 7), np.float32), "mode")


def test_the_exported_kernel_follows_replaced_parameters_attributes_and_forget():
    """The cache was keyed on (address, version) of each parameter: a parameter replaced twice
    could land at the freed address of the exported one and the old kernel was served; an
    attribute the kernel is built from (the residual rule) set after a prediction was not seen
    at all. A change that bumps no version counter (fused Adam) needs ``fast.forget``."""
    from torch import nn

    torch.manual_seed(0)
    m = DARNN(3, 4, 5, hidden=8).eval()
    x, mask = torch.randn(4, 4, 3, 2), torch.ones(4, 4, 3, dtype=torch.bool)
    for _ in range(30):
        m.v_y.weight = nn.Parameter(torch.randn(m.v_y.weight.shape))
        fast.forward(m, x, mask, engine="rust")
        for _ in range(3):
            m.v_y.weight = nn.Parameter(torch.randn(m.v_y.weight.shape))
        got = fast.forward(m, x, mask, engine="rust")
        torch.testing.assert_close(got, fast.forward(m, x, mask, engine="torch"), atol=1e-5, rtol=0)
    m.residual = "position"
    got = fast.forward(m, x, mask, engine="rust")
    torch.testing.assert_close(got, fast.forward(m, x, mask, engine="torch"), atol=1e-5, rtol=0)
    with torch.no_grad():
        m.v_y.weight.data.add_(1.0)  # no version bump: the cached kernel is stale until forget
    fast.forget(m)
    got = fast.forward(m, x, mask, engine="rust")
    torch.testing.assert_close(got, fast.forward(m, x, mask, engine="torch"), atol=1e-5, rtol=0)


def test_an_engine_block_is_its_own_threads():
    """Two threads' ``using`` blocks overlapping: each sees its own engine, and the default is
    the same after both (a swapped module global left "torch" for good)."""
    import threading

    a_in, b_in, a_out = threading.Event(), threading.Event(), threading.Event()
    seen = {}
    before = fast.current_engine()

    def a():
        with fast.using("torch"):
            a_in.set()
            b_in.wait(10)
            seen["A"] = fast.current_engine()
        a_out.set()

    def b():
        a_in.wait(10)
        with fast.using("rust"):
            b_in.set()
            a_out.wait(10)
            seen["B"] = fast.current_engine()

    threads = [threading.Thread(target=f) for f in (a, b)]
    for t in threads:
        t.start()
    for t in threads:
        t.join(20)
    assert seen == {"A": "torch", "B": "rust"} and fast.current_engine() == before
