"""The windows a model reads: one rule that turns a scene's tracks and sample table into a
``ClusterDataset`` (for the pipeline's datasets and the online predictor's frame batches alike),
and a fixed random subset of a dataset that keeps the batched access."""

from __future__ import annotations

from typing import Any

import numpy as np

# What training and evaluation read off a dataset; copied onto Subset wrappers.
DS_ATTRS = (
    "n_members",
    "history",
    "future",
    "framework",
    "n_series",
    "n_classes",
    "radius",
    "definition",
    "threshold",
    "angle_threshold",
    "velocity_prior",
    "prior_future",
)


def cluster_dataset(
    kind: str,
    tracks: Any,
    samples: Any,
    rows: Any = None,
    options: Any = None,
    velocity_prior: bool = False,
    prior_future: int | None = None,
) -> Any:
    """The ``ClusterDataset`` of a run's settings: every dataset the pipeline makes, and the
    online predictor's batch of a frame (:mod:`masi_model.stream`), comes from here, so that a
    model sees its inputs built by one rule. ``options``: the run's
    :class:`~masi_model.evaluation.labels.QtcOptions` (None: the defaults); ``velocity_prior``:
    QTC batches hold the constant-velocity states a model with the velocity skip reads (over
    ``prior_future`` steps: default, the samples' future)."""
    from .dataset import ClusterDataset

    qtc = {} if options is None else options.as_kwargs()
    return ClusterDataset(
        tracks,
        samples,
        kind,
        rows=rows,
        velocity_prior=velocity_prior,
        prior_future=prior_future,
        **qtc,
    )


def limit(ds: Any, max_samples: int, seed: int) -> Any:
    """A fixed random subset of ``max_samples`` items (all of them when 0 or fewer).

    A ``Subset`` that keeps the batched access: ``sub[list]`` and ``__getitems__`` forward the
    whole list to the dataset (one kernel call per scene). ``seed`` must be an int: None would
    draw another subset on every call.
    """
    from masi_fast.arguments import whole_number

    max_samples = whole_number(max_samples, "max_samples", -(2**63))
    seed = whole_number(seed, "seed", 0)
    if max_samples <= 0 or len(ds) <= max_samples:
        return ds
    from torch.utils.data import Subset

    rng = np.random.default_rng(seed)
    idx = np.sort(rng.choice(len(ds), size=max_samples, replace=False))
    sub = Subset(ds, idx.tolist())
    for attr in DS_ATTRS:
        if hasattr(ds, attr):
            setattr(sub, attr, getattr(ds, attr))
    return sub
