"""Step 2, train: every experiment; a finished one is skipped, an interrupted one resumes."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from .. import config as cfgmod
from ..config import RunConfig
from ..rundir import RunDir
from ..windows.build import limit
from .datasets import datasets
from .experiments import Experiment, planned

#: ``train`` keys passed to :class:`~masi_model.training.TrainConfig` as they are.
_PASSED = (
    "hidden",
    "embedding_dim",
    "lr",
    "lr_schedule",
    "weight_decay",
    "mask_fake",
    "augment_mirror",
    "augment_rotate",
    "teacher_forcing",
    "residual",
    "coord_features",
    "heading_frame",
    "own_frame",
    "ts_loss",
    "membership_weight",
    "membership_tau",
    "persistence_skip",
    "velocity_skip",
    "decode",
    "output",
    "select",
    "select_margin",
    "shrink",
    "device",
)


def training_settings(cfg: RunConfig, exp: Experiment) -> Any:
    """The :class:`~masi_model.training.TrainConfig` of one experiment under a run config: the
    ``train`` table on top of its preset's settings for the framework (masi's recommended
    ones, or the paper's)."""
    from ..training.loop import TrainConfig
    from ..training.threads import default_threads

    t = cfg.train
    changes: dict[str, Any] = {key: getattr(t, key) for key in _PASSED}
    changes.update(history=int(exp.history), future=int(exp.future), seed=int(cfg.seed))
    # 0 means "the preset's value" (epochs, batch, threads) or "off" (budgets, clipping).
    for key in ("epochs", "batch_size", "patience", "max_batches_per_epoch"):
        if int(getattr(t, key)) > 0:
            changes[key] = int(getattr(t, key))
    for key in ("grad_clip", "max_time_s"):
        value = getattr(t, key)
        changes[key] = float(value) if value > 0 else None
    changes["num_threads"] = int(t.num_threads) or default_threads()
    changes["init"] = init_name(cfg, exp) if t.init else None
    make = TrainConfig.paper if t.preset == "paper" else TrainConfig.recommended
    return make(exp.framework, **changes)


def init_name(cfg: RunConfig, exp: Experiment) -> str:
    """``train.init``'s checkpoint for an experiment as the run records it: a path, or for a
    shipped set ``pretrained:<name>/train/<experiment>/checkpoints/best.pt`` (the same
    wherever the package is installed, so that an interrupted run resumes after a move)."""
    from ..pretrained import is_name, resolve

    path = init_checkpoint(cfg, exp)  # refuses a set or run without the experiment
    if is_name(cfg.train.init):
        root = resolve(cfg.train.init)  # the set, or a checkpoint in it named as such
        return (
            cfg.train.init
            if path == root
            else f"{cfg.train.init}/{path.relative_to(root).as_posix()}"
        )
    return str(path)


def init_checkpoint(cfg: RunConfig, exp: Experiment) -> Path:
    """The checkpoint ``train.init`` gives an experiment: a checkpoint file as it is, or the
    same experiment's ``best.pt`` in a run directory."""
    root = init_root(cfg)
    path = root if root.is_file() else root / "train" / exp.key / "checkpoints" / "best.pt"
    if not path.is_file():
        raise cfgmod.ConfigError(
            f"train.init = {cfg.train.init!r}: no {path} (train.init needs a run directory "
            f"that trained experiment {exp.key}, or a checkpoint file)"
        )
    return path


def init_root(cfg: RunConfig) -> Path:
    """What ``train.init`` names (a shipped set's folder, a run directory or a checkpoint),
    refused naming the key when it is not there: ``masi run`` checks it before any work."""
    from ..pretrained import resolve

    try:
        root = resolve(cfg.train.init)
    except FileNotFoundError as exc:
        raise cfgmod.ConfigError(f"train.init = {cfg.train.init!r}: {exc}") from None
    if not root.exists():
        raise cfgmod.ConfigError(
            f"train.init = {cfg.train.init!r}: no such run directory or checkpoint ({root})"
        )
    return root


def _check_init_shape(cfg: RunConfig, exp: Experiment, path: Path) -> None:
    """Refuse, before any experiment trains, a ``train.init`` checkpoint of another window or
    size than ``exp``'s (the full check of its options comes when its training starts)."""
    from ..training.checkpoints import DamagedCheckpoint, load_checkpoint

    try:
        theirs = load_checkpoint(path, "cpu").get("model_args", {})
    except DamagedCheckpoint as exc:  # say which setting named the file
        raise DamagedCheckpoint(path, exc.why, f"train.init = {cfg.train.init!r}") from None
    ts = exp.framework == "ts"
    want = {
        "n_series": None if exp.n_members is None else exp.n_members + (1 if ts else 0),
        "history": exp.history,
        "future": exp.future,
        "hidden": cfg.train.hidden,
    }
    diff = [
        f"{k} {theirs.get(k)} (this run: {v})"
        for k, v in want.items()
        if v is not None and theirs.get(k) != v
    ]
    if diff:
        raise cfgmod.ConfigError(
            f"train.init = {cfg.train.init!r}: {path} differs from experiment {exp.key} in "
            f"{', '.join(diff)}: start from a model of the same windows (T_h, T_f at the same "
            "fps, n*) and size"
        )


def check_device(cfg: RunConfig) -> None:
    """Fail before any work when train.device asks for a GPU that is not there."""
    from ..model.devices import resolve_device

    try:
        resolve_device(cfg.train.device)
    except ValueError:
        raise cfgmod.ConfigError(
            f"train.device = {cfg.train.device!r} but torch sees no usable GPU: set "
            'train.device = "auto" (CUDA when present) or "cpu"'
        ) from None


def train(cfg: RunConfig, out: Path) -> dict[str, Any]:
    """Train every experiment; a finished one is skipped, an interrupted one resumes."""
    from ..training import loop as trainer

    run = RunDir(out)
    check_device(cfg)
    roles = run.load_scenes(cfg)
    exps = planned(cfg, roles, run.preprocess_record())
    for exp in exps:  # refuse before the saved config is replaced
        run.check_training_data(cfg, exp.key, record=False)
        if cfg.train.init:
            _check_init_shape(cfg, exp, init_checkpoint(cfg, exp))
        _check_resumable(cfg, exp, run.train_dir(exp.key))
    run.save_config(cfg)
    results = {}
    for i, exp in enumerate(exps, 1):
        print(
            f"[{i}/{len(exps)}] training {exp.framework} "
            f"(R = {exp.radius:g} m, T_f = {exp.horizon_s:g} s)"
        )
        ds = datasets(cfg, roles, exp)
        val = ds.get("val")
        if val is not None:
            # A fixed subset keeps validation from costing as much as the epoch itself.
            val = limit(val, int(cfg.train.max_val_samples), int(cfg.seed))
        folder = run.train_dir(exp.key)
        run.check_training_data(cfg, exp.key)
        try:
            results[exp.key] = trainer.fit(
                training_settings(cfg, exp), ds["train"], val, folder, resume=True
            )
        except trainer.ResumeMismatch as exc:
            raise _other_settings(folder, exc.fields) from None
    return results


def _other_settings(folder: Path, fields: Any) -> cfgmod.ConfigError:
    return cfgmod.ConfigError(
        f"{folder} holds a training with other train settings ({', '.join(fields)} differ): "
        f"to keep it use a new --out, to retrain delete {folder}"
    )


def _check_resumable(cfg: RunConfig, exp: Any, folder: Path) -> None:
    """The refusal ``fit`` would give on resuming ``folder``'s last.pt (other settings, a
    damaged last.pt, a missing best.pt), before any file is written (a refused ``masi train
    --config`` used to leave its config as the run's)."""
    from ..training.checkpoints import load_last

    last = folder / "checkpoints" / "last.pt"
    if last.is_file():
        settings = training_settings(cfg, exp)
        saved = load_last(last, settings, "cpu")[0]["config"]
        diff = settings.resume_differences(saved)
        if diff:
            raise _other_settings(folder, diff)
