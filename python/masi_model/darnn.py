"""The dual-stage attention RNN (Qin et al. 2017) as the paper extends it (Sec. III-B, Fig. 3).

Notation: B samples, T_h history steps, T_f future steps, n series (n* QTC series of the pairs
(ego, member) for the categorical frameworks; 1 + n* coordinate series, ego first, for F^ts),
F features per series and step (the embedding size for QTC indices, 2 for coordinates).

Encoder (Qin et al. eqs. 8-11). For every series k its whole history x^k (T_h * F values) is
compared with the encoder state at every step t:

    e_t^k = v_e^T tanh(W_e [h_{t-1}; s_{t-1}] + U_e x^k),   alpha_t = softmax_k(e_t)

(softmax over the n series, never over a size-1 axis), the weighted input
x~_t = (alpha_t^1 x_t^1, ..., alpha_t^n x_t^n) drives an LSTM cell, h_t = LSTM(h_{t-1}, x~_t).

Decoder (eqs. 12-14, unrolled over the T_f future steps). At every future step t:

    l_t^i = v_d^T tanh(W_d [d_{t-1}; s'_{t-1}] + U_d h_i),   beta_t = softmax_i(l_t)  (over T_h)
    c_t = sum_i beta_t^i h_i
    d_t = LSTM(d_{t-1}, w~^T [y_{t-1}; c_t] + b~)
    y_t = V_y (W_y [d_t; c_t] + b_w) + b_v

so each future step has its own temporal context c_t. y_{t-1} is the previous prediction
(at t = 1 the last observed value; with teacher forcing the true previous value). For QTC
indices the previous prediction enters as the expected embedding softmax(logits) @ E (kept
differentiable), a true value as its embedding row. Outputs: logits over the dictionary
(B, T_f, n, n_classes) or coordinates (B, T_f, n, 2).

Differences from Qin et al., stated: Qin's decoder consumes the *known* target history and
emits one step; here the target is the n series themselves and the decoder is rolled forward
from the last observation. c_t (not c_{t-1}) feeds the decoder update, so the step's own
context is used. Qin's attention sizes (T for the input attention, m for the temporal one) are
the defaults.
"""

from __future__ import annotations

import warnings
from typing import Any

import torch
from torch import nn


class InputAttention(nn.Module):
    """Qin et al. eqs. 8-9: a distribution over the n series from the encoder state."""

    def __init__(self, hidden: int, series_len: int, attn_dim: int) -> None:
        super().__init__()
        self.w_e = nn.Linear(2 * hidden, attn_dim, bias=False)
        self.u_e = nn.Linear(series_len, attn_dim)
        self.v_e = nn.Linear(attn_dim, 1, bias=False)

    def precompute(self, series: torch.Tensor) -> torch.Tensor:
        """U_e x^k for every series: (B, n, L) -> (B, n, attn_dim); independent of t."""
        return self.u_e(series)

    def forward(self, h: torch.Tensor, s: torch.Tensor, ux: torch.Tensor) -> torch.Tensor:
        """alpha_t: (B, n), a softmax over the series axis."""
        e = self.v_e(torch.tanh(self.w_e(torch.cat([h, s], dim=1)).unsqueeze(1) + ux))
        return torch.softmax(e.squeeze(2), dim=1)


class TemporalAttention(nn.Module):
    """Qin et al. eqs. 12-13: a distribution over the T_h encoder states from the decoder state."""

    def __init__(self, enc_hidden: int, dec_hidden: int, attn_dim: int) -> None:
        super().__init__()
        self.w_d = nn.Linear(2 * dec_hidden, attn_dim, bias=False)
        self.u_d = nn.Linear(enc_hidden, attn_dim)
        self.v_d = nn.Linear(attn_dim, 1, bias=False)

    def forward(self, d: torch.Tensor, s: torch.Tensor, uh: torch.Tensor) -> torch.Tensor:
        """beta_t: (B, T_h), a softmax over the time axis."""
        e = self.v_d(torch.tanh(self.w_d(torch.cat([d, s], dim=1)).unsqueeze(1) + uh))
        return torch.softmax(e.squeeze(2), dim=1)


class DARNN(nn.Module):
    """Dual-stage attention RNN over n series, predicting all of them for T_f steps.

    Args:
        n_series: n, the number of input (and output) series; >= 2 for a meaningful input
            attention (a warning otherwise).
        history: T_h >= 2 (the temporal softmax needs at least two steps).
        future: T_f >= 1 decoder steps.
        n_classes: dictionary size (82 / 730) for QTC indices; None for coordinates.
        hidden: LSTM size of encoder and decoder (the paper: 256).
        embedding_dim: size of the learned embedding of QTC indices (categorical only).
        coord_dim: features per series and step for coordinates (2).
        input_attn_dim: size of the input attention (default: T_h, as Qin et al.).
        temporal_attn_dim: size of the temporal attention (default: ``hidden``).
        residual: coordinates only: the output layer predicts the displacement from the
            previous position (the last observation, then the previous prediction) instead of
            the position itself. Off by default (the paper); a zero output layer is then the
            "stand still" forecast.
    """

    def __init__(
        self,
        n_series: int,
        history: int,
        future: int,
        *,
        n_classes: int | None = None,
        hidden: int = 256,
        embedding_dim: int = 32,
        coord_dim: int = 2,
        input_attn_dim: int | None = None,
        temporal_attn_dim: int | None = None,
        residual: bool = False,
    ) -> None:
        super().__init__()
        for name, value, low in (
            ("n_series", n_series, 1),
            ("history", history, 2),
            ("future", future, 1),
            ("hidden", hidden, 1),
            ("embedding_dim", embedding_dim, 1),
            ("coord_dim", coord_dim, 1),
        ):
            if not isinstance(value, int) or isinstance(value, bool) or value < low:
                raise ValueError(f"{name} must be an integer >= {low}, got {value!r}")
        if n_classes is not None and (not isinstance(n_classes, int) or n_classes < 2):
            raise ValueError(f"n_classes must be None or an integer >= 2, got {n_classes!r}")
        if n_series == 1:
            warnings.warn(
                "DARNN with a single series: the input attention is a softmax over one element "
                "(always 1.0), i.e. switched off",
                stacklevel=2,
            )
        if residual and n_classes is not None:
            raise ValueError("residual=True is for coordinates (n_classes=None) only")
        self.residual = bool(residual)
        self.n_series, self.history, self.future = n_series, history, future
        self.n_classes, self.hidden = n_classes, hidden
        self.categorical = n_classes is not None
        self.features = embedding_dim if self.categorical else coord_dim
        self.embedding = nn.Embedding(n_classes, embedding_dim) if self.categorical else None
        f = self.features
        self.input_attention = InputAttention(hidden, history * f, input_attn_dim or history)
        self.encoder = nn.LSTMCell(n_series * f, hidden)
        self.temporal_attention = TemporalAttention(hidden, hidden, temporal_attn_dim or hidden)
        self.dec_in = nn.Linear(n_series * f + hidden, hidden)
        self.decoder = nn.LSTMCell(hidden, hidden)
        self.w_y = nn.Linear(2 * hidden, hidden)
        out_per_series = n_classes if self.categorical else coord_dim
        self.v_y = nn.Linear(hidden, n_series * out_per_series)
        self.out_per_series = out_per_series

    # -- construction arguments (saved with checkpoints) -------------------------------------
    @property
    def init_args(self) -> dict[str, Any]:
        """The constructor's arguments, to rebuild the model from a checkpoint."""
        return {
            "n_series": self.n_series,
            "history": self.history,
            "future": self.future,
            "n_classes": self.n_classes,
            "hidden": self.hidden,
            "embedding_dim": self.embedding.embedding_dim if self.embedding is not None else 32,
            "coord_dim": self.features if not self.categorical else 2,
            "input_attn_dim": self.input_attention.u_e.out_features,
            "temporal_attn_dim": self.temporal_attention.u_d.out_features,
            "residual": self.residual,
        }

    def _features(self, x: torch.Tensor) -> torch.Tensor:
        """(B, T, n) indices -> (B, T, n, E); coordinates pass through as float."""
        if self.categorical:
            if x.dtype not in (torch.int64, torch.int32, torch.int16, torch.uint8):
                raise TypeError(f"x must hold integer QTC indices, got dtype {x.dtype}")
            return self.embedding(x.long())
        if not x.is_floating_point():
            raise TypeError(f"x must hold float coordinates, got dtype {x.dtype}")
        return x

    def _check(self, x: torch.Tensor) -> None:
        want = (self.history, self.n_series) + (() if self.categorical else (self.features,))
        if x.dim() != len(want) + 1 or tuple(x.shape[1:]) != want:
            raise ValueError(
                f"x must have shape (B, {', '.join(map(str, want))}), got {tuple(x.shape)}"
            )

    def forward(
        self,
        x: torch.Tensor,
        *,
        y: torch.Tensor | None = None,
        teacher_forcing: float = 0.0,
        generator: torch.Generator | None = None,
        return_attention: bool = False,
    ) -> torch.Tensor | tuple[torch.Tensor, dict[str, torch.Tensor]]:
        """Predict T_f steps of every series.

        Args:
            x: (B, T_h, n) int64 indices or (B, T_h, n, 2) float coordinates.
            y: true future (B, T_f, n[, 2]); only read when ``teacher_forcing`` > 0.
            teacher_forcing: probability, per future step, of feeding the true previous value
                to the decoder instead of the prediction (0 = off, the default).
            generator: torch generator for the teacher-forcing draws (reproducible).
            return_attention: also return {"input": (B, T_h, n), "temporal": (B, T_f, T_h)}.

        Returns:
            logits (B, T_f, n, n_classes) or coordinates (B, T_f, n, 2) [, attention].
        """
        self._check(x)
        if teacher_forcing > 0:
            if y is None:
                raise ValueError("teacher_forcing > 0 needs the true future y")
            want_y = (x.shape[0], self.future) + tuple(x.shape[2:])
            if tuple(y.shape) != want_y:
                raise ValueError(f"y must have shape {want_y}, got {tuple(y.shape)}")
        feats = self._features(x)  # (B, T_h, n, F)
        b = feats.shape[0]
        hidden = self.hidden
        series = feats.permute(0, 2, 1, 3).reshape(b, self.n_series, -1)  # x^k: (B, n, T_h*F)
        ux = self.input_attention.precompute(series)
        h = feats.new_zeros(b, hidden)
        s = feats.new_zeros(b, hidden)
        enc_states, alphas = [], []
        for t in range(self.history):
            alpha = self.input_attention(h, s, ux)  # (B, n)
            x_tilde = (alpha.unsqueeze(2) * feats[:, t]).reshape(b, -1)
            h, s = self.encoder(x_tilde, (h, s))
            enc_states.append(h)
            alphas.append(alpha)
        enc = torch.stack(enc_states, dim=1)  # (B, T_h, H)
        uh = self.temporal_attention.u_d(enc)

        prev = feats[:, -1].reshape(b, -1)  # y_0: last observed value of every series
        true_feats = self._features(y) if (teacher_forcing > 0 and y is not None) else None
        d = feats.new_zeros(b, hidden)
        sd = feats.new_zeros(b, hidden)
        outputs, betas = [], []
        for t in range(self.future):
            beta = self.temporal_attention(d, sd, uh)  # (B, T_h)
            context = torch.bmm(beta.unsqueeze(1), enc).squeeze(1)  # (B, H)
            d, sd = self.decoder(self.dec_in(torch.cat([prev, context], dim=1)), (d, sd))
            out = self.v_y(self.w_y(torch.cat([d, context], dim=1)))
            out = out.view(b, self.n_series, self.out_per_series)
            if self.residual:
                out = out + prev.view(b, self.n_series, self.out_per_series)
            outputs.append(out)
            betas.append(beta)
            if t + 1 < self.future:
                use_true = (
                    true_feats is not None
                    and torch.rand((), generator=generator).item() < teacher_forcing
                )
                if use_true:
                    prev = true_feats[:, t].reshape(b, -1)
                elif self.categorical:
                    prev = (torch.softmax(out, dim=2) @ self.embedding.weight).reshape(b, -1)
                else:
                    prev = out.reshape(b, -1)
        pred = torch.stack(outputs, dim=1)  # (B, T_f, n, C) or (B, T_f, n, 2)
        if return_attention:
            return pred, {"input": torch.stack(alphas, 1), "temporal": torch.stack(betas, 1)}
        return pred


__all__ = ["DARNN", "InputAttention", "TemporalAttention"]
