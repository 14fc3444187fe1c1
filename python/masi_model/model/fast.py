"""Prediction with a trained DA-RNN through masi_fast's Rust kernel instead of torch.

Online prediction is 5 encoder and T_f decoder steps of small products, where torch spends most
of its time per operation rather than on arithmetic; the kernel
(:class:`masi_fast.darnn.DarnnKernel`, ``rust/src/darnn/``) runs the same recurrences with the
same folded decoder (:mod:`masi_model.model.folded`) in f32, a batch's chunks shared by the
calling thread and helper threads. For QTC indices the embeddings and the skips come from
tables made by the torch model's own functions once per export (every state's embedding, the
skips' rows), the kernel returns the output layer and the factored head's logits are torch's
again. For coordinates the kernel also makes the inputs and turns the positions back from the
heading frame (``rust/src/darnn/coords.rs``, the rules of :mod:`masi_model.model.motion`):
about twenty small torch operations would otherwise cost as much as the network for one ego.
The result equals the torch path up to float rounding (``tests/test_fast.py``); within the
kernel every sample's arithmetic is the same whatever else is in its batch.

Which path predicts: ``engine`` "auto" (the default: the kernel for a float32 model on the
CPU, torch otherwise), "rust" (the kernel, an error where it cannot run) or "torch" (always
torch, e.g. to compare). The default comes from the environment variable ``MASI_ENGINE`` and
can be changed with :func:`set_engine` or for a block with :func:`using`; the CLI's
``--engine`` sets it. Training always uses torch (gradients).
"""

from __future__ import annotations

import contextlib
import contextvars
import functools
import os
import weakref
from collections.abc import Iterator
from typing import Any

import numpy as np
import torch

from .skips import skip_rows, skip_tables

ENGINES = ("auto", "rust", "torch")
_engine = os.environ.get("MASI_ENGINE", "auto")
_kernels: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


def check_engine(name: str) -> str:
    """``name`` if it is an engine, else ValueError naming the choices."""
    if name not in ENGINES:
        raise ValueError(f"engine must be one of {ENGINES}, got {name!r}")
    return name


def set_engine(name: str) -> None:
    """The default engine of every prediction ("auto", "rust" or "torch")."""
    global _engine
    _engine = check_engine(name)


#: A :func:`using` block's engine, per thread / task (a module global swapped by blocks in
#: two threads left one thread's engine in the other's block, and for good after both).
_block: contextvars.ContextVar[str | None] = contextvars.ContextVar("masi_engine", default=None)


def current_engine() -> str:
    """The engine now: a :func:`using` block's, else ``MASI_ENGINE`` or :func:`set_engine`'s."""
    return check_engine(_block.get() or _engine)


@contextlib.contextmanager
def using(name: str | None) -> Iterator[None]:
    """Predict with engine ``name`` inside the block (None: leave the default); the block is
    this thread's (or asyncio task's) own."""
    if name is None:
        yield
        return
    token = _block.set(check_engine(name))
    try:
        yield
    finally:
        _block.reset(token)


@functools.cache
def _kernel_class():
    try:
        from masi_fast.darnn import DarnnKernel
    except ImportError:  # an extension built before the kernel existed
        return None
    return DarnnKernel


def _why_not(model: torch.nn.Module, x: torch.Tensor) -> str | None:
    """Why the kernel cannot run this forward pass (None: it can). A model's parameters
    share one device and dtype (``Module.to``), so its first one stands for all."""
    if _kernel_class() is None:
        return "this masi_fast has no DarnnKernel (rebuild it: pip install .)"
    params = _parameters(model, first=True)
    if not params:
        return "the model has no parameters"
    first = params[0]
    if x.device.type != "cpu" or first.device.type != "cpu":
        return "the model or its input is not on the CPU"
    if first.dtype != torch.float32:
        return "the model is not float32"
    return None


def uses_kernel(model: torch.nn.Module, x: torch.Tensor, engine: str | None = None) -> bool:
    """Whether ``engine`` (None: the default) predicts ``x`` with the Rust kernel."""
    name = check_engine(engine or current_engine())
    if name == "torch":
        return False
    why = _why_not(model, x)
    if why is not None and name == "rust":
        raise ValueError(f"engine 'rust' cannot predict here: {why}")
    return why is None


def forward(
    model: torch.nn.Module,
    x: torch.Tensor,
    x_mask: torch.Tensor | None = None,
    engine: str | None = None,
    *,
    raw: bool = False,
    prior: torch.Tensor | None = None,
) -> torch.Tensor:
    """``model(x, x_mask=x_mask, raw=raw, prior=prior)`` without gradients, by ``engine``
    (None: the default): logits (B, T_f, n, C) for QTC indices (with ``raw``, the factored
    output's symbol scores (B, T_f, n, K)), coordinates (B, T_f, n, 2) for F^ts."""
    with torch.no_grad():
        if not uses_kernel(model, x, engine):
            if model.categorical:
                _check_indices(model, x, prior)
                return model(x, raw=raw, prior=prior)
            return model(x, x_mask=x_mask)
        model._check(x, x_mask, prior)
        if model.categorical:
            _check_indices(model, x, prior)
            return _forward_qtc(model, x, raw, prior)
        return _forward_coords(model, x, x_mask)


def _np(t: torch.Tensor) -> np.ndarray:
    return np.ascontiguousarray(t.detach().to(torch.float32).numpy())


def _check_indices(model, x: torch.Tensor, prior: torch.Tensor | None) -> None:
    """QTC indices outside the model's dictionary are a ValueError on both engines (the
    kernel's table lookups and torch's factored head would wrap a negative one). Here, not in
    the model's forward, so that training on a GPU does not wait for the check each batch."""
    for name, states in (("x", x), ("prior", prior)):
        if states is None or not states.numel():
            continue
        lo, hi = (int(v) for v in torch.aminmax(states))
        if lo < 0 or hi >= model.n_classes:
            raise ValueError(
                f"{name} must hold QTC indices in [0, {model.n_classes}), got values "
                f"from {lo} to {hi}"
            )


def _qtc_inputs(model, x: torch.Tensor, prior: torch.Tensor | None) -> tuple[Any, np.ndarray, list]:
    """The kernel of a QTC model and its inputs: the embedded history (B, T_h, n, E), rows
    of the table of every state's embedding (DARNN._embed of each state: the values
    ``_embed`` gives a batch, as long as the one-hot product sums a row alike in any batch),
    and DARNN._skip's values as table rows the kernel reads at each step (the tables made
    once per export, beside the kernel)."""
    kernel, (embeddings, tables) = _exported(model)
    states = x.long().numpy()
    last = states[:, -1]
    rows = skip_rows(model, last, None if prior is None else prior.long().numpy(), tables)
    return kernel, embeddings[states], rows


def _forward_qtc(model, x: torch.Tensor, raw: bool, prior: torch.Tensor | None) -> torch.Tensor:
    kernel, feats, rows = _qtc_inputs(model, x, prior)
    out = torch.from_numpy(kernel.forward(feats, model.future, skip_rows=rows))
    return model.head.logits(out) if model.head is not None and not raw else out


def forward_decoded(
    model: torch.nn.Module, x: torch.Tensor, prior: torch.Tensor | None = None
) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """A factored QTC model's scores (B, T_f, n, K) and their decoding by its rule (states
    (B, T_f, n) int64, log p(state) float32) in one kernel call: ``forward(..., raw=True)``
    then :func:`decode_factored`, the same values, each chunk decoded on the kernel's thread
    that made it. For the Rust engine only (:func:`uses_kernel`)."""
    with torch.no_grad():
        model._check(x, None, prior)
        _check_indices(model, x, prior)
        kernel, feats, rows = _qtc_inputs(model, x, prior)
        scores, states, log_p = kernel.forward_decoded(
            feats, model.future, model.decode_rule, skip_rows=rows
        )
    return torch.from_numpy(scores), torch.from_numpy(states), torch.from_numpy(log_p)


def _forward_coords(model, x: torch.Tensor, x_mask: torch.Tensor | None) -> torch.Tensor:
    mask = torch.ones(x.shape[:3], dtype=torch.bool) if x_mask is None else x_mask.bool()
    out = kernel_of(model).forward_coords(_np(x), mask.numpy(), model.future)
    return torch.from_numpy(out)


def decode_factored(scores: torch.Tensor, rule: str) -> tuple[torch.Tensor, torch.Tensor]:
    """:meth:`~masi_model.model.qtc_head.FactoredHead.decode` by masi_fast (the same rule
    and ties): (states (...) int64, log p(state) (...) float32) of (..., K) scores."""
    from masi_fast.darnn import decode_factored as rust_decode

    flat = scores.detach().float().cpu().reshape(-1, scores.shape[-1]).numpy()
    states, log_p = rust_decode(flat, rule)
    shape = tuple(scores.shape[:-1])
    return torch.from_numpy(states).view(shape), torch.from_numpy(log_p).view(shape)


def _parameters(model: torch.nn.Module, first: bool = False) -> list[torch.Tensor]:
    """What ``model.parameters()`` yields (shared ones twice; in another order), the modules'
    own dicts walked in a plain loop, at a fraction of its cost (this runs at each
    prediction); with ``first``, only the first one met (or none)."""
    found: list[torch.Tensor] = []
    stack = [model]
    while stack:
        module = stack.pop()
        if module is None:
            continue
        for p in module._parameters.values():
            if p is not None:
                found.append(p)
                if first:
                    return found
        stack.extend(module._modules.values())
    return found


#: The model's attributes the kernel is built from (set again after a first prediction, they
#: must export it again: torch reads them at every call).
_BUILT_FROM = ("residual", "coord_features", "heading_frame", "decode_rule", "categorical")


def _state_key(model: torch.nn.Module) -> tuple:
    """What the exported kernel was made from: every parameter itself (the cache holds them,
    so a replaced one is never mistaken for a new tensor at its freed address), its version
    counter (an in-place change), and the attributes of :data:`_BUILT_FROM`. Not seen: a
    change that bumps no version counter (``p.data`` writes, torch's fused Adam / AdamW on
    the CPU): call :func:`forget` after one (training does, each epoch)."""
    params = _parameters(model)
    return (
        tuple(params),
        tuple(p._version for p in params),
        tuple(getattr(model, a, None) for a in _BUILT_FROM),
    )


def _same_key(a: tuple, b: tuple) -> bool:
    return (
        len(a[0]) == len(b[0])
        and all(x is y for x, y in zip(a[0], b[0], strict=True))
        and a[1:] == b[1:]
    )


def forget(model: torch.nn.Module) -> None:
    """Drop the model's exported kernel: the next prediction exports its weights again."""
    _kernels.pop(model, None)


def kernel_of(model: torch.nn.Module):
    """The model's Rust kernel, exported once and again after its weights change."""
    return _exported(model)[0]


def _exported(model: torch.nn.Module) -> tuple[Any, tuple | None]:
    """(the model's kernel, None or for QTC (every state's embedding (C, E) float32, its skip
    tables)), made again after a weight change."""
    key = _state_key(model)
    cached = _kernels.get(model)
    if cached is not None and _same_key(cached[0], key):
        return cached[1]
    qtc = None
    if model.categorical:
        with torch.no_grad():
            every = torch.arange(model.n_classes)
            qtc = (_np(model._embed(every)), skip_tables(model))
    entry = (_build(model), qtc)
    _kernels[model] = (key, entry)
    return entry


def export_weights(model: torch.nn.Module) -> dict[str, np.ndarray]:
    """The named float32 matrices of ``DarnnKernel``: every map laid out for row vectors
    (``x @ W``) and the decoder folded as :class:`~masi_model.model.folded.FoldedDecoder`
    folds it (what depends on the encoder states is applied to them in the kernel)."""
    h = model.hidden
    ia, ta = model.input_attention, model.temporal_attention
    enc, cell, dec_in = model.encoder, model.decoder, model.dec_in
    with torch.no_grad():
        w_prev, w_ctx = dec_in.weight[:, :-h], dec_in.weight[:, -h:]
        out = model.v_y.weight @ model.w_y.weight  # (n O, 2H)
        out_bias = model.v_y.weight @ model.w_y.bias + model.v_y.bias
        gates_bias = cell.weight_ih @ dec_in.bias + cell.bias_ih + cell.bias_hh
        named = {
            "w_e": ia.w_e.weight.t(),
            "u_e": ia.u_e.weight.t(),
            "u_e_bias": ia.u_e.bias,
            "v_e": ia.v_e.weight[0],
            "enc_ih": enc.weight_ih.t(),
            "enc_hh": enc.weight_hh.t(),
            "enc_bias": enc.bias_ih + enc.bias_hh,
            "u_d": ta.u_d.weight.t(),
            "u_d_bias": ta.u_d.bias,
            "w_d": ta.w_d.weight.t(),
            "v_d": ta.v_d.weight[0],
            "dec_prev": (cell.weight_ih @ w_prev).t(),
            "dec_hh": cell.weight_hh.t(),
            "ctx": torch.cat([cell.weight_ih @ w_ctx, out[:, h:]]).t(),
            "ctx_bias": torch.cat([gates_bias, out_bias]),
            "out_d": out[:, :h].t(),
        }
        return {k: _np(v) for k, v in named.items()}


def _build(model: torch.nn.Module):
    kernel = _kernel_class()
    weights = export_weights(model)
    common = {"history": model.history, "n_series": model.n_series}
    if not model.categorical:
        return kernel(
            weights,
            feedback="coords",
            residual=model.residual,
            motion=model.coord_features == "motion",
            heading=model.heading_frame,
            **common,
        )
    if model.head is not None:
        return kernel(weights, feedback="factored", embedding=_np(model.head.vectors), **common)
    return kernel(weights, feedback="dictionary", embedding=_np(model.embedding.weight), **common)


__all__ = [
    "ENGINES",
    "check_engine",
    "current_engine",
    "decode_factored",
    "export_weights",
    "forward",
    "forward_decoded",
    "kernel_of",
    "set_engine",
    "using",
    "uses_kernel",
]
