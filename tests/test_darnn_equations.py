"""The DA-RNN computes the paper's equations: a tiny model with fixed random weights against a
forward pass written here in numpy, straight from Qin et al.'s equations as the paper uses them
(read from the module's ``state_dict``, float64):

    encoder   e_t^k = v_e^T tanh(W_e [h_{t-1}; s_{t-1}] + U_e x^k),  alpha_t = softmax_k(e_t)
              h_t = LSTM(h_{t-1}, (alpha_t^1 x_t^1, ..., alpha_t^n x_t^n))
    decoder   l_t^i = v_d^T tanh(W_d [d_{t-1}; s'_{t-1}] + U_d h_i),  beta_t = softmax_i(l_t)
              c_t = sum_i beta_t^i h_i,  d_t = LSTM(d_{t-1}, w~^T [y_{t-1}; c_t] + b~)
    output    y_t = V_y (W_y [d_t; c_t] + b_w) + b_v

(LSTM gates i, f, g, o: c' = f c + i g, h' = o tanh(c')). y_0 is the last observed value; a
predicted QTC state is fed back as its expected embedding softmax(y_t) E. Checked: the input
attention and state of the first encoder step, the temporal attention, state and output of the
first decoder step, then every step, for the paper's options (coordinates and QTC indices) and
masi's (the velocity residual with motion features; the persistence skip), both through the
training path and through the folded decoder used without gradients."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from masi_model.model import DARNN

pytestmark = pytest.mark.usefixtures("one_torch_thread")

B, N, TH, TF, HID = 2, 3, 4, 3, 5


def sigmoid(z):
    return 1.0 / (1.0 + np.exp(-z))


def scores(p: dict, layer: str, sub: str, state: np.ndarray, keys: np.ndarray) -> np.ndarray:
    """The paper's attention scores, one per key: v^T tanh(W [state] + U key + b) (input
    attention: e_t^k over the series, sub "e"; temporal attention: l_t^i over the encoder
    states, sub "d")."""
    v, w = p[f"{layer}v_{sub}.weight"][0], p[f"{layer}w_{sub}.weight"]
    u, b = p[f"{layer}u_{sub}.weight"], p[f"{layer}u_{sub}.bias"]
    return np.array([v @ np.tanh(w @ state + u @ key + b) for key in keys])


def softmax(z, axis=-1):
    z = z - z.max(axis=axis, keepdims=True)
    e = np.exp(z)
    return e / e.sum(axis=axis, keepdims=True)


def lstm(p, prefix, x, h, c):
    """One LSTMCell step (PyTorch's gate order: input, forget, cell, output)."""
    gates = p[prefix + "weight_ih"] @ x + p[prefix + "bias_ih"] + p[prefix + "weight_hh"] @ h
    gates = gates + p[prefix + "bias_hh"]
    i, f, g, o = np.split(gates, 4)
    c = sigmoid(f) * c + sigmoid(i) * np.tanh(g)
    return sigmoid(o) * np.tanh(c), c


def by_hand(p, feats, skip=None, out_rule=None, feedback=None, embed=None):
    """The paper's forward pass for one sample.

    feats: (T_h, n, F) per-step inputs of every series. ``out_rule(out, t)`` turns the output
    layer (n, out) into the prediction of step t, ``feedback(pred, t)`` the prediction into the
    decoder's next input (n, F); ``skip`` (n, out) is added to the output layer (the
    persistence skip). Returns the predictions and every intermediate quantity."""
    th, n, f = feats.shape
    hid = p["encoder.weight_hh"].shape[1]
    series = feats.transpose(1, 0, 2).reshape(n, th * f)  # x^k: the whole history of series k
    h, s = np.zeros(hid), np.zeros(hid)
    alphas, enc = [], []
    for t in range(th):
        alpha = softmax(scores(p, "input_attention.", "e", np.concatenate([h, s]), series))
        x_tilde = (alpha[:, None] * feats[t]).reshape(-1)
        h, s = lstm(p, "encoder.", x_tilde, h, s)
        alphas.append(alpha)
        enc.append(h)
    enc = np.array(enc)  # (T_h, H)
    d, sd = np.zeros(hid), np.zeros(hid)
    prev = feats[-1].reshape(-1)  # y_0: the last observed value of every series
    betas, dec, outs, preds = [], [], [], []
    for t in range(TF):
        beta = softmax(scores(p, "temporal_attention.", "d", np.concatenate([d, sd]), enc))
        context = beta @ enc
        dec_input = p["dec_in.weight"] @ np.concatenate([prev, context]) + p["dec_in.bias"]
        d, sd = lstm(p, "decoder.", dec_input, d, sd)
        y = p["v_y.weight"] @ (p["w_y.weight"] @ np.concatenate([d, context]) + p["w_y.bias"])
        y = (y + p["v_y.bias"]).reshape(n, -1)
        if skip is not None:
            y = y + skip
        pred = out_rule(y, t)
        prev = feedback(pred, y, t).reshape(-1)
        betas.append(beta)
        dec.append(d)
        outs.append(y)
        preds.append(pred)
    return {
        "alpha": np.array(alphas),
        "enc": enc,
        "beta": np.array(betas),
        "dec": np.array(dec),
        "out": np.array(outs),
        "pred": np.array(preds),
    }


def _fixed(model: DARNN, seed: int) -> dict[str, np.ndarray]:
    """Every weight drawn at random (the residual rules' zero-initialised output layer too),
    as float64 numpy arrays."""
    gen = torch.Generator().manual_seed(seed)
    model.double()
    with torch.no_grad():
        for name, w in model.named_parameters():
            w.copy_(torch.randn(w.shape, generator=gen, dtype=w.dtype))
            if name == "skip_weight":
                w.fill_(1.7)
    model.eval()
    return {k: v.detach().numpy().copy() for k, v in model.state_dict().items()}


def _run(model, x, mask=None):
    """The module's predictions, attentions and LSTM states, through the training path
    (gradients on) and the folded decoder (no gradients)."""
    states = {"enc": [], "dec": []}
    hooks = [
        model.encoder.register_forward_hook(lambda m, i, o: states["enc"].append(o[0])),
        model.decoder.register_forward_hook(lambda m, i, o: states["dec"].append(o[0])),
    ]
    extra = {} if mask is None else {"x_mask": mask}
    try:
        with torch.enable_grad():
            pred, att = model(x, return_attention=True, **extra)
    finally:
        for hk in hooks:
            hk.remove()
    with torch.no_grad():
        folded, fatt = model(x, return_attention=True, **extra)
    return {
        "pred": pred.detach().numpy(),
        "alpha": att["input"].detach().numpy(),
        "beta": att["temporal"].detach().numpy(),
        "enc": torch.stack(states["enc"], 1).detach().numpy(),
        "dec": torch.stack(states["dec"], 1).detach().numpy(),
        "folded": folded.numpy(),
        "folded_beta": fatt["temporal"].numpy(),
    }


def _compare(got, want, b, pred_key="pred"):
    tol = {"rtol": 1e-9, "atol": 1e-12}
    # The first encoder step: input attention at h_0 = s_0 = 0, then the LSTM.
    np.testing.assert_allclose(got["alpha"][b, 0], want["alpha"][0], **tol)
    np.testing.assert_allclose(got["enc"][b, 0], want["enc"][0], **tol)
    # The first decoder step: temporal attention over the encoder states, LSTM, output.
    np.testing.assert_allclose(got["beta"][b, 0], want["beta"][0], **tol)
    np.testing.assert_allclose(got["dec"][b, 0], want["dec"][0], **tol)
    np.testing.assert_allclose(got[pred_key][b, 0], want["pred"][0], **tol)
    # Every step.
    for name in ("alpha", "enc", "beta", "dec", "pred"):
        np.testing.assert_allclose(got[name][b], want[name], **tol, err_msg=name)
    # The folded decoder (prediction without gradients) computes the same.
    np.testing.assert_allclose(got["folded"][b], want["pred"], rtol=1e-9, atol=1e-10)
    np.testing.assert_allclose(got["folded_beta"][b], want["beta"], rtol=1e-9, atol=1e-12)
    assert want["alpha"].shape == (TH, N) and want["beta"].shape == (TF, TH)
    np.testing.assert_allclose(want["alpha"].sum(-1), 1.0)
    assert want["alpha"].std() > 0.01 and want["beta"].std() > 0.01  # not flat


def _coords(seed: int) -> torch.Tensor:
    gen = torch.Generator().manual_seed(seed)
    steps = torch.randn(B, TH, N, 2, generator=gen, dtype=torch.float64) * 0.3
    return torch.cumsum(steps, dim=1) + torch.randn(B, 1, N, 2, generator=gen, dtype=torch.float64)


def test_paper_coordinates():
    """F^ts as the paper has it: positions in, positions out, each fed back."""
    model = DARNN(N, TH, TF, hidden=HID)
    p = _fixed(model, 0)
    x = _coords(1)
    got = _run(model, x)
    for b in range(B):
        want = by_hand(
            p,
            x[b].numpy(),
            out_rule=lambda y, t: y,
            feedback=lambda pred, y, t: pred,
        )
        _compare(got, want, b)


def test_paper_qtc_indices():
    """F^QTC-4 as the paper has it: embedded indices in, logits out, the expected embedding of
    each step's distribution fed back."""
    model = DARNN(N, TH, TF, n_classes=82, hidden=HID, embedding_dim=3)
    p = _fixed(model, 2)
    emb = p["embedding.weight"]
    x = torch.randint(0, 82, (B, TH, N), generator=torch.Generator().manual_seed(3))
    got = _run(model, x)
    for b in range(B):
        want = by_hand(
            p,
            emb[x[b].numpy()],
            out_rule=lambda y, t: y,
            feedback=lambda pred, y, t: softmax(y) @ emb,
        )
        _compare(got, want, b)
        np.testing.assert_array_equal(
            model.decode(torch.from_numpy(got["pred"]))[b], want["pred"].argmax(-1)
        )


def test_masi_qtc_persistence_skip():
    """masi's persistence skip: skip_weight * onehot(last observed state) added to every
    step's logits (and so to what is fed back)."""
    model = DARNN(N, TH, TF, n_classes=82, hidden=HID, embedding_dim=3, persistence_skip=True)
    p = _fixed(model, 4)
    emb = p["embedding.weight"]
    x = torch.randint(0, 82, (B, TH, N), generator=torch.Generator().manual_seed(5))
    got = _run(model, x)
    for b in range(B):
        skip = 1.7 * np.eye(82)[x[b, -1].numpy()]
        want = by_hand(
            p,
            emb[x[b].numpy()],
            skip=skip,
            out_rule=lambda y, t: y,
            feedback=lambda pred, y, t: softmax(y) @ emb,
        )
        _compare(got, want, b)


def test_masi_velocity_residual_with_motion_features():
    """masi's F^ts: per-step features (x, y, vx, vy, present), and the output (a, b) turning
    each series' last velocity v: next = previous + (1 + a) v + b v_perp."""
    model = DARNN(N, TH, TF, hidden=HID, residual="velocity", coord_features="motion")
    p = _fixed(model, 6)
    x = _coords(7)
    mask = torch.ones(B, TH, N, dtype=torch.bool)
    got = _run(model, x, mask)
    for b in range(B):
        pos = x[b].numpy()
        vel = np.concatenate([np.zeros((1, N, 2)), np.diff(pos, axis=0)])
        feats = np.concatenate([pos, vel, np.ones((TH, N, 1))], axis=-1)
        v = pos[-1] - pos[-2]
        perp = np.stack([-v[:, 1], v[:, 0]], axis=-1)
        track = [pos[-1]]

        def out_rule(y, t, track=track, v=v, perp=perp):
            return track[t] + (1 + y[:, :1]) * v + y[:, 1:2] * perp

        def feedback(pred, y, t, track=track):
            track.append(pred)
            return np.concatenate([pred, pred - track[t], np.ones((N, 1))], axis=-1)

        want = by_hand(p, feats, out_rule=out_rule, feedback=feedback)
        _compare(got, want, b)
