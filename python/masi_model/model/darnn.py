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
from collections.abc import Callable
from typing import Any

import torch
from torch import nn

from . import decoding, motion, qtc_head
from .folded import FoldedDecoder
from .options import check_options, check_sizes, residual_rule
from .skips import init_skips, skip_scores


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
        coord_dim: coordinates per point (2).
        input_attn_dim: size of the input attention (default: T_h, as Qin et al.).
        temporal_attn_dim: size of the temporal attention (default: ``hidden``).
        residual: coordinates only, how the output layer becomes the next position (see
            :mod:`masi_model.model.motion`): "none" (the position itself, the paper), "position"
            (a displacement: a zero output is "stand still"; True means this) or "velocity"
            (a change of the series' last velocity: a zero output is constant velocity). The
            output layer starts at zero for the residual rules.
        coord_features: coordinates only, the per-step inputs: "position" (x, y, the paper) or
            "motion" (x, y, velocity, present flag).
        heading_frame: coordinates only, predict in the frame where the ego's last velocity
            points along +x (outputs are rotated back).
        own_frame: coordinates only, members that never came within 1.2 m of the ego over
            the history take their own window's ego track when a batch is scored with its
            windows (:mod:`masi_model.evaluation.own_frame`; the network is the same).
        persistence_skip: QTC only, add ``skip_weight * onehot(last observed state)`` to the
            logits of every future step (``skip_weight`` learned, starting where the last
            state has about 90 % of the probability): the network learns the changes from
            "nothing changes". With the factored output the skip raises each symbol's last
            value (and "impossible" when the last state was impossible).
        velocity_skip: QTC only, add ``w_v * onehot(prior[t])`` at each future step t, where
            ``prior`` are the QTC states of constant velocity (:mod:`masi_model.model.skips`;
            ``forward`` then needs ``prior``). Alone, a zero output layer is the QTC labels
            of constant velocity; with the persistence skip, the network weighs both.
        output: QTC only, the embedding and output layer (:mod:`masi_model.model.qtc_head`):
            "dictionary" (a free vector / logit per state, the paper) or "factored" (through
            the states' symbol values; the same softmax over the dictionary, far cheaper for
            the 730 states of QTC_C2).
        decode: QTC only, how logits become states (:mod:`masi_model.model.decoding`): "argmax"
            (the paper) or "min_distance" (the least expected d_QTC).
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
        residual: bool | str = False,
        coord_features: str = "position",
        heading_frame: bool = False,
        own_frame: bool = False,
        persistence_skip: bool = False,
        velocity_skip: bool = False,
        decode: str = "argmax",
        output: str = "dictionary",
    ) -> None:
        super().__init__()
        check_sizes(n_series, history, future, hidden, embedding_dim, coord_dim, n_classes)
        if n_series == 1:
            warnings.warn(
                "DARNN with a single series: the input attention is a softmax over one element "
                "(always 1.0), i.e. switched off",
                stacklevel=2,
            )
        self.categorical = n_classes is not None
        self.residual = residual_rule(residual)
        if output not in qtc_head.OUTPUTS or (output != "dictionary" and not self.categorical):
            raise ValueError(f"output must be one of {qtc_head.OUTPUTS} (QTC only), got {output!r}")
        check_options(
            self.categorical,
            self.residual,
            coord_features,
            heading_frame,
            persistence_skip or velocity_skip,
            decode,
            coord_dim,
        )
        self.n_series, self.history, self.future = n_series, history, future
        self.n_classes, self.hidden = n_classes, hidden
        self.coord_dim, self.coord_features = coord_dim, coord_features
        self.heading_frame, self.persistence_skip = bool(heading_frame), bool(persistence_skip)
        self.velocity_skip, self.own_frame = bool(velocity_skip), bool(own_frame)
        if self.own_frame and self.categorical:
            raise ValueError("own_frame is for coordinates (n_classes=None) only")
        self.decode_rule = decode
        self.features = embedding_dim if self.categorical else motion.FEATURES[coord_features]
        self.output, self.embedding_dim = output, embedding_dim
        self.embedding = None
        self.head = None
        if output == "factored":
            self.head = qtc_head.FactoredHead(decoding.variant_of(n_classes), embedding_dim)
        elif self.categorical:
            self.embedding = nn.Embedding(n_classes, embedding_dim)
        f = self.features
        self.input_attention = InputAttention(hidden, history * f, input_attn_dim or history)
        self.encoder = nn.LSTMCell(n_series * f, hidden)
        self.temporal_attention = TemporalAttention(hidden, hidden, temporal_attn_dim or hidden)
        self.dec_in = nn.Linear(n_series * f + hidden, hidden)
        self.decoder = nn.LSTMCell(hidden, hidden)
        self.w_y = nn.Linear(2 * hidden, hidden)
        out_per_series = n_classes if self.categorical else coord_dim
        if self.head is not None:
            out_per_series = self.head.n_scores
        self.v_y = nn.Linear(hidden, n_series * out_per_series)
        self.out_per_series = out_per_series
        if self.residual != "none":
            nn.init.zeros_(self.v_y.weight)
            nn.init.zeros_(self.v_y.bias)
        init_skips(self)
        self._factors = None
        if self.categorical and decode == "min_distance":
            self._factors = decoding.distance_factors(decoding.variant_of(n_classes))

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
            "embedding_dim": self.embedding_dim if self.categorical else 32,
            "coord_dim": self.coord_dim,
            "input_attn_dim": self.input_attention.u_e.out_features,
            "temporal_attn_dim": self.temporal_attention.u_d.out_features,
            "residual": self.residual,
            "coord_features": self.coord_features,
            "heading_frame": self.heading_frame,
            "own_frame": self.own_frame,
            "persistence_skip": self.persistence_skip,
            "velocity_skip": self.velocity_skip,
            "decode": self.decode_rule,
            "output": self.output,
        }

    def decode(self, logits: torch.Tensor) -> torch.Tensor:
        """Predicted QTC indices (B, T_f, n) of this model's logits, by its ``decode`` rule."""
        if not self.categorical:
            raise TypeError("decode() is for the categorical (QTC) frameworks")
        return decoding.decode(logits, self.decode_rule, self._factors)

    def _check(
        self, x: torch.Tensor, x_mask: torch.Tensor | None, prior: torch.Tensor | None = None
    ) -> None:
        want = (self.history, self.n_series) + (() if self.categorical else (self.coord_dim,))
        if x.dim() != len(want) + 1 or tuple(x.shape[1:]) != want:
            raise ValueError(
                f"x must have shape (B, {', '.join(map(str, want))}), got {tuple(x.shape)}"
            )
        if self.categorical:
            if x.dtype not in (torch.int64, torch.int32, torch.int16, torch.uint8):
                raise TypeError(f"x must hold integer QTC indices, got dtype {x.dtype}")
        elif not x.is_floating_point():
            raise TypeError(f"x must hold float coordinates, got dtype {x.dtype}")
        if x_mask is not None and tuple(x_mask.shape) != tuple(x.shape[:3]):
            raise ValueError(
                f"x_mask must have shape {tuple(x.shape[:3])} (B, T_h, n), got "
                f"{tuple(x_mask.shape)}"
            )
        want_prior = (x.shape[0], self.future, self.n_series)
        if prior is not None and (tuple(prior.shape) != want_prior or prior.is_floating_point()):
            raise ValueError(
                f"prior must be integer QTC states of shape {want_prior} (B, T_f, n), got "
                f"{tuple(prior.shape)} {prior.dtype}"
            )

    def _encode(self, feats: torch.Tensor) -> tuple[torch.Tensor, list[torch.Tensor]]:
        """Encoder states (B, T_h, H) and the input attention of every step."""
        b = feats.shape[0]
        series = feats.permute(0, 2, 1, 3).reshape(b, self.n_series, -1)  # x^k: (B, n, T_h*F)
        ux = self.input_attention.precompute(series)
        h = feats.new_zeros(b, self.hidden)
        s = feats.new_zeros(b, self.hidden)
        enc_states, alphas = [], []
        for t in range(self.history):
            alpha = self.input_attention(h, s, ux)  # (B, n)
            x_tilde = (alpha.unsqueeze(2) * feats[:, t]).reshape(b, -1)
            h, s = self.encoder(x_tilde, (h, s))
            enc_states.append(h)
            alphas.append(alpha)
        return torch.stack(enc_states, dim=1), alphas

    def forward(
        self,
        x: torch.Tensor,
        *,
        x_mask: torch.Tensor | None = None,
        y: torch.Tensor | None = None,
        teacher_forcing: float = 0.0,
        generator: torch.Generator | None = None,
        return_attention: bool = False,
        raw: bool = False,
        prior: torch.Tensor | None = None,
    ) -> torch.Tensor | tuple[torch.Tensor, dict[str, torch.Tensor]]:
        """Predict T_f steps of every series.

        Args:
            x: (B, T_h, n) int64 indices or (B, T_h, n, 2) float coordinates.
            x_mask: coordinates only, (B, T_h, n) bool, True where a point is real (default:
                all real); read by the "motion" features, the heading frame and the residual
                rules (which start from each series' last seen position).
            y: true future (B, T_f, n[, 2]); only read when ``teacher_forcing`` > 0.
            teacher_forcing: probability, per future step, of feeding the true previous value
                to the decoder instead of the prediction (0 = off, the default).
            generator: torch generator for the teacher-forcing draws (reproducible).
            return_attention: also return {"input": (B, T_h, n), "temporal": (B, T_f, T_h)}.
            raw: the factored output's symbol scores (B, T_f, n, 3m + 1) instead of the
                logits (what the training loss reads; see :mod:`masi_model.model.qtc_head`).
            prior: QTC with the velocity skip only, (B, T_f, n) int64: the QTC states of
                constant velocity (``batch["prior"]``; see :mod:`masi_model.model.skips`).

        Returns:
            logits (B, T_f, n, n_classes) or coordinates (B, T_f, n, 2) [, attention].
        """
        self._check(x, x_mask, prior)
        if teacher_forcing > 0:
            if y is None:
                raise ValueError("teacher_forcing > 0 needs the true future y")
            want_y = (x.shape[0], self.future) + tuple(x.shape[2:])
            if tuple(y.shape) != want_y:
                raise ValueError(f"y must have shape {want_y}, got {tuple(y.shape)}")
        if self.categorical:
            pred, alphas, betas = self._forward_qtc(x, y, teacher_forcing, generator, raw, prior)
        else:
            pred, alphas, betas = self._forward_coords(x, x_mask, y, teacher_forcing, generator)
        if return_attention:
            return pred, {"input": torch.stack(alphas, 1), "temporal": torch.stack(betas, 1)}
        return pred

    def _decoder_step(
        self, prev: torch.Tensor, state: tuple, enc: torch.Tensor, uh: torch.Tensor
    ) -> tuple[torch.Tensor, tuple, torch.Tensor]:
        """One decoder step: (output layer (B, n, out), new state, temporal attention)."""
        d, sd = state
        beta = self.temporal_attention(d, sd, uh)  # (B, T_h)
        context = torch.bmm(beta.unsqueeze(1), enc).squeeze(1)  # (B, H)
        d, sd = self.decoder(self.dec_in(torch.cat([prev, context], dim=1)), (d, sd))
        out = self.v_y(self.w_y(torch.cat([d, context], dim=1)))
        return out.view(prev.shape[0], self.n_series, self.out_per_series), (d, sd), beta

    def _stepper(self, enc: torch.Tensor, uh: torch.Tensor) -> Callable:
        """The decoder step of this forward pass: the paper's while gradients are needed,
        else the same step with its linear maps folded (:mod:`masi_model.model.folded`)."""
        if torch.is_grad_enabled():
            return lambda prev, state: self._decoder_step(prev, state, enc, uh)
        return FoldedDecoder(self, enc, uh).step

    def _use_true(self, t: int, rate: float, generator: torch.Generator | None) -> bool:
        return (
            rate > 0 and t + 1 < self.future and (torch.rand((), generator=generator).item() < rate)
        )

    def _embed(self, indices: torch.Tensor) -> torch.Tensor:
        if self.head is not None:
            return self.head.embed(indices)
        return self.embedding(indices.long())

    def _skip(self, last: torch.Tensor, prior: torch.Tensor | None) -> torch.Tensor | None:
        """What the skips add to the output layer, (B, S, n, out) or None
        (:func:`~masi_model.model.skips.skip_scores`)."""
        return skip_scores(self, last, prior)

    def _forward_qtc(self, x, y, teacher_forcing, generator, raw, prior):
        feats = self._embed(x)  # (B, T_h, n, E)
        b = feats.shape[0]
        enc, alphas = self._encode(feats)
        uh = self.temporal_attention.u_d(enc)
        skip = self._skip(x[:, -1], prior)
        prev = feats[:, -1].reshape(b, -1)  # y_0: last observed value of every series
        state = (feats.new_zeros(b, self.hidden), feats.new_zeros(b, self.hidden))
        outputs, betas = [], []
        step = self._stepper(enc, uh)
        for t in range(self.future):
            out, state, beta = step(prev, state)
            if skip is not None:
                out = out + skip[:, min(t, skip.shape[1] - 1)]
            outputs.append(out)
            betas.append(beta)
            if self._use_true(t, teacher_forcing, generator):
                prev = self._embed(y[:, t]).reshape(b, -1)
            elif self.head is not None:
                prev = self.head.expected_embedding(out).reshape(b, -1)
            else:
                prev = (torch.softmax(out, dim=2) @ self.embedding.weight).reshape(b, -1)
        pred = torch.stack(outputs, dim=1)
        if self.head is not None and not raw:
            pred = self.head.logits(pred)
        return pred, alphas, betas

    def _forward_coords(self, x, x_mask, y, teacher_forcing, generator):
        mask = torch.ones(x.shape[:3], dtype=torch.bool, device=x.device)
        if x_mask is not None:
            mask = x_mask.to(x.device).bool()
        angle = motion.heading(x, mask) if self.heading_frame else None
        if angle is not None:
            x = motion.rotate(x, -angle)
            if y is not None:
                y = motion.rotate(y, -angle)
        feats = motion.features(x, mask, self.coord_features)  # (B, T_h, n, F)
        b = feats.shape[0]
        enc, alphas = self._encode(feats)
        uh = self.temporal_attention.u_d(enc)
        # the last seen point of every series (a missing last point's fill is no position:
        # with motion features the first fed-back velocity is measured from it)
        pos, last_velocity = motion.last_state(x, mask)
        prev = feats[:, -1].reshape(b, -1)  # y_0: last observed value of every series
        state = (feats.new_zeros(b, self.hidden), feats.new_zeros(b, self.hidden))
        step, rule = self._stepper(enc, uh), motion.Stepper(self.residual, last_velocity)
        outputs, betas = [], []
        for t in range(self.future):
            out, state, beta = step(prev, state)
            new = rule(out, pos)
            outputs.append(new)
            betas.append(beta)
            if self._use_true(t, teacher_forcing, generator):
                new = y[:, t]
            prev = motion.feedback(new, pos, self.coord_features).reshape(b, -1)
            pos = new
        pred = torch.stack(outputs, dim=1)
        if angle is not None:
            pred = motion.rotate(pred, angle)
        return pred, alphas, betas


__all__ = ["DARNN", "InputAttention", "TemporalAttention"]
