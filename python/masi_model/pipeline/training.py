"""Step 2, train: every experiment; a finished one is skipped, an interrupted one resumes."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from .. import config as cfgmod
from .datasets import datasets, limit
from .experiments import Experiment, planned
from .rundir import RunDir


def train_config(cfg: dict, exp: Experiment) -> Any:
    """The :class:`~masi_model.train.TrainConfig` of one experiment under a run config: the
    paper's hyper-parameters of its framework, changed by the ``train`` table."""
    from ..train import TrainConfig

    t = cfg["train"]
    changes: dict[str, Any] = {
        "history": int(exp.history),
        "future": int(exp.future),
        "hidden": int(t["hidden"]),
        "embedding_dim": int(t["embedding_dim"]),
        "lr": float(t["lr"]),
        "seed": int(cfg["seed"]),
        "device": t["device"],
        "mask_fake": bool(t["mask_fake"]),
        "teacher_forcing": float(t["teacher_forcing"]),
    }
    # 0 in the config means "the paper's value" (epochs, batch) or "off" (budgets, patience).
    for key in ("epochs", "batch_size"):
        if int(t[key]) > 0:
            changes[key] = int(t[key])
    for key in ("patience", "max_batches_per_epoch"):
        if int(t[key]) > 0:
            changes[key] = int(t[key])
    return TrainConfig.paper(exp.framework, **changes)


def check_device(cfg: dict) -> None:
    """Fail before any work when train.device asks for a GPU that is not there."""
    from ..utils import resolve_device

    try:
        resolve_device(cfg["train"]["device"])
    except ValueError:
        raise cfgmod.ConfigError(
            f"train.device = {cfg['train']['device']!r} but torch sees no usable GPU: set "
            'train.device = "auto" (CUDA when present) or "cpu"'
        ) from None


def train(cfg: dict, out: Path) -> dict[str, Any]:
    """Train every experiment; a finished one is skipped, an interrupted one resumes."""
    from .. import train as trainer

    run = RunDir(out)
    check_device(cfg)
    roles = run.load_scenes(cfg)
    exps = planned(cfg, roles, run.preprocess_record())
    for exp in exps:  # refuse before the saved config is replaced
        run.check_training_data(cfg, exp.key, record=False)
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
            val = limit(val, int(cfg["train"]["max_val_samples"]), int(cfg["seed"]))
        folder = run.train_dir(exp.key)
        run.check_training_data(cfg, exp.key)
        try:
            results[exp.key] = trainer.fit(
                train_config(cfg, exp), ds["train"], val, folder, resume=True
            )
        except trainer.ResumeMismatch as exc:
            raise cfgmod.ConfigError(
                f"{folder} holds a training with other train settings "
                f"({', '.join(exc.fields)} differ): to keep it use a new --out, to retrain "
                f"delete {folder}"
            ) from None
    return results
