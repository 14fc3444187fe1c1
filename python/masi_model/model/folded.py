"""The DA-RNN's decoder step for prediction without gradients, with its linear maps folded.

Training runs the decoder as the paper writes it (:meth:`DARNN._decoder_step`). Without
gradients the same step needs fewer and cheaper operations, because every linear map that
follows another one can be multiplied out once per forward pass, and everything computed from
the encoder states alone can be computed before the loop:

- the decoder input w~ᵀ[y_{t-1}; c_t] + b~ only feeds the LSTM's input gates, so W_ih w~ is one
  matrix (its y part applied to y_{t-1}, its context part to c_t);
- the output layer V_y(W_y[d_t; c_t] + b_w) + b_v is one matrix A (A_d d_t + A_c c_t + a);
- c_t = Σ_i β_t^i h_i, so W c_t = Σ_i β_t^i (W h_i): the context parts of the gates and of the
  output are projections of the encoder states, weighted by the step's attention — one
  batched product per step instead of three (the biases ride along, the weights sum to one).

The result equals the training path up to float rounding (tested); online prediction, where
the decoder's small matrix products dominate, is the reason (``benches/bench_stream.py``).
"""

from __future__ import annotations

import torch
from torch import nn


class FoldedDecoder:
    """One forward pass's decoder, folded (see the module docs); ``step`` replaces
    :meth:`DARNN._decoder_step`."""

    def __init__(self, model: nn.Module, enc: torch.Tensor, uh: torch.Tensor) -> None:
        h = model.hidden
        self.b, self.n, self.h = enc.shape[0], model.n_series, h
        self.out_per_series = model.out_per_series
        attention = model.temporal_attention
        self.uh = uh  # (B, T_h, A)
        self.w_d = attention.w_d.weight.t()  # (2H, A)
        self.v_d = attention.v_d.weight.t()  # (A, 1)
        cell, dec_in = model.decoder, model.dec_in
        w_prev, w_ctx = dec_in.weight[:, :-h], dec_in.weight[:, -h:]
        self.g_prev = (cell.weight_ih @ w_prev).t()  # (n F, 4H)
        self.w_hh = cell.weight_hh.t()  # (H, 4H)
        gates_bias = cell.weight_ih @ dec_in.bias + cell.bias_ih + cell.bias_hh
        out = model.v_y.weight @ model.w_y.weight  # (n out, 2H)
        out_bias = model.v_y.weight @ model.w_y.bias + model.v_y.bias
        self.a_d = out[:, :h].t()  # (H, n out)
        ctx_maps = torch.cat([cell.weight_ih @ w_ctx, out[:, h:]])  # (4H + n out, H)
        bias = torch.cat([gates_bias, out_bias])
        self.enc_maps = torch.addmm(bias, enc.reshape(-1, h), ctx_maps.t()).view(
            self.b, enc.shape[1], -1
        )  # (B, T_h, 4H + n out): what c_t brings to the gates and the output, per state

    def step(
        self, prev: torch.Tensor, state: tuple[torch.Tensor, torch.Tensor]
    ) -> tuple[torch.Tensor, tuple[torch.Tensor, torch.Tensor], torch.Tensor]:
        """(output layer (B, n, out), new (d, s), temporal attention (B, T_h))."""
        d, s = state
        h, g = self.h, 4 * self.h
        query = torch.cat([d, s], dim=1) @ self.w_d  # W_d [d_{t-1}; s'_{t-1}]
        scores = (torch.tanh(query.unsqueeze(1) + self.uh) @ self.v_d).view(self.b, 1, -1)
        beta = torch.softmax(scores, dim=2)  # (B, 1, T_h)
        ctx = torch.bmm(beta, self.enc_maps).view(self.b, -1)
        gates = torch.addmm(torch.addmm(ctx[:, :g], prev, self.g_prev), d, self.w_hh)
        sig = torch.sigmoid(gates)  # LSTM gate order: input, forget, cell, output
        s = torch.addcmul(sig[:, h : 2 * h] * s, sig[:, :h], torch.tanh(gates[:, 2 * h : 3 * h]))
        d = sig[:, 3 * h :] * torch.tanh(s)
        out = torch.addmm(ctx[:, g:], d, self.a_d)
        return out.view(self.b, self.n, self.out_per_series), (d, s), beta.view(self.b, -1)


__all__ = ["FoldedDecoder"]
