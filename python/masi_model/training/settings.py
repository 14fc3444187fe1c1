"""The hyper-parameters of one training run (:class:`TrainConfig`), the paper's by default."""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, fields
from typing import Any

from masi_fast.arguments import is_positive_number

from ..frameworks import Framework, get_framework

#: Fields that change nothing in the trajectory: a resumed run may differ in them (epochs: a
#: larger budget continues; under the cosine schedule with a warning, see check_resumable).
RESUME_FREE = frozenset(
    {
        "epochs",
        "device",
        "num_workers",
        "num_threads",
        "progress",
        "max_time_s",
        "eval_batch_size",
    }
)
#: Fields added after checkpoints were first written, with the value those checkpoints had.
ADDED_SINCE: dict[str, Any] = {"velocity_skip": False, "shrink": ()}


@dataclass
class TrainConfig:
    """Hyper-parameters of one training run (defaults: the paper's, for F^QTC; see ``paper``).

    Attributes:
        framework: "QTC-4", "QTC-6" or "ts".
        history, future: T_h and T_f in steps; None = take them from the dataset (checked
            against it otherwise).
        hidden: LSTM size of encoder and decoder (paper: 256).
        embedding_dim: learned embedding of QTC indices (categorical frameworks).
        lr: Adam learning rate (paper: 0.001).
        batch_size: global batch size (paper: 10 for QTC, 5 for ts).
        epochs: maximum epochs (paper: 120 for QTC, 80 for ts).
        seed: seeds the initial weights, the shuffling and teacher forcing.
        device: "auto" (CUDA when present), "cpu", "cuda", "cuda:N".
        teacher_forcing: probability per decoder step of feeding the true previous value
            during training (0 = off, the paper).
        mask_fake: leave fake series out of the loss (off = the paper). QTC: a series whose
            history and future are all impossible; ts: positions with ``y_mask`` False.
        patience: early stopping after this many epochs without a validation improvement
            larger than ``min_delta`` (None = off).
        max_batches_per_epoch: budget: stop each epoch after this many batches (None = all).
        max_time_s: budget: stop training after this many seconds (checked per batch in one
            process, per epoch under DDP); a run cut by time is not bit-reproducible, and
            resuming it (e.g. with a larger budget) continues training.
        num_workers: DataLoader workers.
        grad_clip: clip the gradient norm to this value (None = off).
        eval_batch_size: batch size of the validation pass.
        num_threads: torch CPU threads while training (None = leave torch's setting). On a
            small shared CPU, 1 is often much faster than oversubscribed cores.
        residual: F^ts only, how the output becomes the next position (see
            :mod:`masi_model.model.motion`): "none" (the paper's direct coordinates), "position"
            (displacements; ``True`` means this) or "velocity" (changes of the last velocity:
            an untrained network is constant velocity).
        coord_features: F^ts only: "position" (the paper) or "motion" (+ velocity, presence).
        heading_frame: F^ts only: predict in the ego's heading frame.
        own_frame: F^ts only: members that never came within 1.2 m of the ego (strangers)
            take their own window's ego track when scored (:mod:`masi_model.evaluation.own_frame`).
        ts_loss: F^ts only: "rmse" (the paper) or "l2" (the mean Euclidean error of the real
            positions, the quantity ADE measures).
        membership_weight, membership_tau: F^ts only: weight (0 = off) and softness in metres
            of a logistic loss on whether each member is inside the cluster radius (and
            present) at every future step -- what the QTC labels of F^ts depend on (a member
            outside R, or gone, is "impossible"). The ego's position is held fixed in it.
        persistence_skip: F^QTC only: logits start from "the last observed state persists".
        velocity_skip: F^QTC only: logits also start from the QTC states of constant velocity
            (:mod:`masi_model.model.skips`; the datasets must be built with
            ``velocity_prior=True``). With ``select = "metric"`` the untrained model with
            this skip alone -- exactly the ``cv,1`` / ``cv,2`` labels -- is a candidate too.
            On in a run config's masi preset (``[train] velocity_skip``), whose datasets
            carry the prior; off in :meth:`recommended`, which cannot know that a dataset
            built by hand does.
        decode: F^QTC only: "argmax" (the paper) or "min_distance" (the least expected d_QTC).
        output: F^QTC only: "dictionary" (the paper's embedding and output layer) or
            "factored" (through the states' symbols, :mod:`masi_model.model.qtc_head`).
        augment_mirror: mirror half the training samples (QTC labels relabelled, q3/q4
            swapped in sign).
        augment_rotate: F^ts only: rotate every training sample by a random angle.
        lr_schedule: "constant" (the paper) or "cosine" (a one-epoch warm-up, then cosine decay
            to 0 over ``epochs``).
        weight_decay: Adam's L2 weight decay.
        select: which epoch's weights are kept as ``best.pt``: "loss" (the lowest validation
            loss, the paper) or "metric" (the scores the user is shown, measured on the
            validation set: μ(d_QTC) for F^QTC; μ(d_QTC) of F^ts,1 and F^ts,2 and the ego's
            ADE for F^ts). With "metric" the untrained model -- exactly persistence / constant
            velocity for masi's models -- is a candidate too, and a trained epoch is kept only
            when none of its scores is worse than the untrained model's and one is better by
            more than ``select_margin`` standard errors of the paired per-window difference
            (0 = any improvement counts).
        shrink: F^ts with the "velocity" rule, ``select = "metric"`` and no ``init``: each
            epoch is also scored with its output layer scaled by each of these factors in
            (0, 1) -- the predicted correction to constant velocity shrunk towards it (0
            would be constant velocity) -- and the best of them by the selection's rule is
            the epoch's candidate (:func:`masi_model.training.selection.epoch_scores`).
            Set to () where it does not apply: F^QTC, another residual rule, ``select =
            "loss"``, fine-tuning (``init``: its prior is the checkpoint). () = off.
        init: a checkpoint (``best.pt`` of a run of the same shape) to start from instead of
            random weights (fine-tuning); None = from scratch. With ``select = "metric"`` the
            checkpoint itself is a candidate beside the untrained baseline.
        deterministic: turn on torch's deterministic algorithms while training.
        progress: tqdm progress bars (rank 0).
    """

    framework: str = "QTC-4"
    history: int | None = None
    future: int | None = None
    hidden: int = 256
    embedding_dim: int = 32
    lr: float = 1e-3
    batch_size: int = 10
    epochs: int = 120
    seed: int = 0
    device: str = "auto"
    teacher_forcing: float = 0.0
    mask_fake: bool = False
    patience: int | None = None
    min_delta: float = 0.0
    max_batches_per_epoch: int | None = None
    max_time_s: float | None = None
    num_workers: int = 0
    grad_clip: float | None = None
    eval_batch_size: int = 64
    num_threads: int | None = None
    residual: str = "none"
    coord_features: str = "position"
    heading_frame: bool = False
    own_frame: bool = False
    ts_loss: str = "rmse"
    membership_weight: float = 0.0
    membership_tau: float = 0.3
    persistence_skip: bool = False
    velocity_skip: bool = False
    decode: str = "argmax"
    output: str = "dictionary"
    augment_mirror: bool = False
    augment_rotate: bool = False
    lr_schedule: str = "constant"
    weight_decay: float = 0.0
    select: str = "loss"
    select_margin: float = 2.0
    shrink: tuple[float, ...] = ()
    init: str | None = None
    deterministic: bool = True
    progress: bool = True

    def __post_init__(self) -> None:
        fw = get_framework(self.framework)
        self.framework = fw.name
        if isinstance(self.residual, bool):
            self.residual = "position" if self.residual else "none"
        self._check_choices(fw)
        ints = {
            "hidden": 1,
            "embedding_dim": 1,
            "batch_size": 1,
            "epochs": 0,
            "num_workers": 0,
            "eval_batch_size": 1,
        }
        for name, low in ints.items():
            v = getattr(self, name)
            if not isinstance(v, int) or isinstance(v, bool) or v < low:
                raise ValueError(f"TrainConfig.{name} must be an integer >= {low}, got {v!r}")
        for name, low in (("history", 2), ("future", 1), ("patience", 1), ("num_threads", 1)):
            v = getattr(self, name)
            if v is not None and (not isinstance(v, int) or isinstance(v, bool) or v < low):
                raise ValueError(
                    f"TrainConfig.{name} must be None or an integer >= {low}, got {v!r}"
                )
        v = self.max_batches_per_epoch
        if v is not None and (not isinstance(v, int) or v < 1):
            raise ValueError(f"TrainConfig.max_batches_per_epoch must be None or >= 1, got {v!r}")
        if not is_positive_number(self.lr):
            raise ValueError(f"TrainConfig.lr must be a finite number > 0, got {self.lr!r}")
        tf = self.teacher_forcing
        if isinstance(tf, bool) or not isinstance(tf, (int, float)) or not 0.0 <= tf <= 1.0:
            raise ValueError(f"TrainConfig.teacher_forcing must be in [0, 1], got {tf!r}")
        md = self.min_delta  # a number, finite: NaN kept no epoch, a negative one a worse one
        if isinstance(md, bool) or not isinstance(md, (int, float)) or not 0 <= md < math.inf:
            raise ValueError(f"TrainConfig.min_delta must be a finite number >= 0, got {md!r}")
        for name in ("max_time_s", "grad_clip"):
            v = getattr(self, name)
            if v is not None and not is_positive_number(v, finite=False):
                raise ValueError(f"TrainConfig.{name} must be None or a number > 0, got {v!r}")
        if isinstance(self.seed, bool) or not isinstance(self.seed, int) or self.seed >= 2**32:
            # the epochs' generators seed with seed * 1_000_003 + epoch, a 64-bit integer
            raise ValueError(f"TrainConfig.seed must be an integer < 2**32, got {self.seed!r}")

    def _check_choices(self, fw: Framework) -> None:
        for name, options in CHOICES.items():
            if getattr(self, name) not in options:
                raise ValueError(
                    f"TrainConfig.{name} must be one of {options}, got {getattr(self, name)!r}"
                )
        for name in ("membership_weight", "weight_decay", "select_margin"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not 0 <= v < math.inf:
                raise ValueError(f"TrainConfig.{name} must be a number >= 0, got {v!r}")
        shrink = self.shrink
        if not isinstance(shrink, (tuple, list)) or not all(
            isinstance(a, (int, float)) and not isinstance(a, bool) and 0 < a < 1 for a in shrink
        ):
            raise ValueError(
                f"TrainConfig.shrink must be a tuple of factors in (0, 1), got {shrink!r}"
            )
        # () where no factor applies (F^QTC, another rule, loss selection, fine-tuning): such
        # a run resumes a checkpoint made before the option without a mismatch
        applies = self.residual == "velocity" and self.select == "metric" and not self.init
        self.shrink = tuple(float(a) for a in shrink) if applies and not fw.categorical else ()
        if not is_positive_number(self.membership_tau):
            raise ValueError(
                f"TrainConfig.membership_tau must be a number > 0, got {self.membership_tau!r}"
            )

    @property
    def spec(self) -> Framework:
        """The :class:`~masi_model.frameworks.Framework` of this run."""
        return get_framework(self.framework)

    @classmethod
    def paper(cls, framework: str, **overrides: Any) -> TrainConfig:
        """The paper's hyper-parameters (Sec. IV) for ``framework``, with ``overrides``.

        QTC-4 / QTC-6: T_h = 10, batch 10, 120 epochs; ts: T_h = 5, batch 5, 80 epochs; all:
        Adam, lr 0.001, hidden 256.
        """
        fw = get_framework(framework)
        base = {
            "framework": fw.name,
            "history": fw.history,
            "batch_size": fw.batch_size,
            "epochs": fw.epochs,
            "hidden": 256,
            "lr": 1e-3,
        }
        _check_fields(cls, overrides)
        base.update(overrides)
        return cls(**base)

    @classmethod
    def recommended(cls, framework: str, **overrides: Any) -> TrainConfig:
        """masi's recommended settings for ``framework`` (the ``train`` defaults of a run
        config; see README "Training"), with ``overrides``.

        Both: 12 epochs (F^ts) or 8 (F^QTC-4, F^QTC-6), batch 256, Adam lr 0.002 with a
        cosine schedule, gradient clipping at 1, fake series left out of the loss, mirror
        augmentation, hidden 64, the checkpoint chosen by the validation scores
        (``select = "metric"``, the untrained model among the candidates). F^ts: the "velocity"
        residual rule, motion features, the ego's heading frame, random rotations, the L2
        loss, the cluster-membership term (weight 0.3) and shrunk candidates in the
        selection (``shrink`` 0.25 / 0.5 / 0.75). F^QTC: the factored output, the
        persistence skip and min-distance decoding.
        """
        fw = get_framework(framework)
        base: dict[str, Any] = {
            "framework": fw.name,
            "history": fw.history,
            "epochs": RECOMMENDED_EPOCHS[fw.name],
            **RECOMMENDED_COMMON,
            **(RECOMMENDED_QTC if fw.categorical else RECOMMENDED_TS),
        }
        _check_fields(cls, overrides)
        base.update(overrides)
        return cls(**base)

    def to_dict(self) -> dict[str, Any]:
        """Plain-dict form (JSON-able)."""
        return asdict(self)

    def resume_differences(self, saved: dict[str, Any]) -> list[str]:
        """The fields in which ``saved`` (a checkpoint's config) differs from this config,
        leaving out those that change nothing in the trajectory (epochs, device, ...)."""
        saved = {**ADDED_SINCE, **saved}  # a checkpoint older than an option had its old value
        then = {k: v for k, v in saved.items() if k not in RESUME_FREE}
        now = {k: v for k, v in self.to_dict().items() if k not in RESUME_FREE}
        return sorted(k for k in set(then) | set(now) if then.get(k) != now.get(k))

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> TrainConfig:
        """Inverse of :meth:`to_dict`; unknown keys raise a ValueError naming them."""
        valid = {f.name for f in fields(cls)}
        unknown = set(d) - valid
        if unknown:
            raise ValueError(
                f"unknown TrainConfig key(s) {sorted(unknown)}; valid: {sorted(valid)}"
            )
        return cls(**d)


def _check_fields(cls: type, overrides: dict[str, Any]) -> None:
    unknown = set(overrides) - {f.name for f in fields(cls)}
    if unknown:
        raise ValueError(
            f"unknown TrainConfig field(s) {sorted(unknown)}; valid: "
            f"{', '.join(f.name for f in fields(cls))}"
        )


#: The string options of TrainConfig and their values.
CHOICES: dict[str, tuple[str, ...]] = {
    "residual": ("none", "position", "velocity"),
    "coord_features": ("position", "motion"),
    "ts_loss": ("rmse", "l2"),
    "decode": ("argmax", "min_distance"),
    "output": ("dictionary", "factored"),
    "lr_schedule": ("constant", "cosine"),
    "select": ("loss", "metric"),
}

#: masi's recommended settings (see :meth:`TrainConfig.recommended`).
RECOMMENDED_EPOCHS: dict[str, int] = {"QTC-4": 8, "QTC-6": 8, "ts": 12}
RECOMMENDED_COMMON: dict[str, Any] = {
    "batch_size": 256,
    "hidden": 64,
    "embedding_dim": 16,
    "lr": 2e-3,
    "lr_schedule": "cosine",
    "grad_clip": 1.0,
    "mask_fake": True,
    "augment_mirror": True,
    "select": "metric",
}
RECOMMENDED_TS: dict[str, Any] = {
    "residual": "velocity",
    "coord_features": "motion",
    "heading_frame": True,
    "own_frame": True,
    "augment_rotate": True,
    "ts_loss": "l2",
    "membership_weight": 0.3,
    "shrink": (0.25, 0.5, 0.75),
}
RECOMMENDED_QTC: dict[str, Any] = {
    "persistence_skip": True,
    "decode": "min_distance",
    "output": "factored",
}
