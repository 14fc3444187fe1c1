"""The run config's defaults: every table and key a config may set, with its value when left
out, and the paper's training settings (``train.preset = "paper"``)."""

from __future__ import annotations

import re
from typing import Any

from ..frameworks import FRAMEWORKS
from ..training.settings import RECOMMENDED_COMMON, RECOMMENDED_QTC, RECOMMENDED_TS

#: masi's recommended training values: one source for the run config and TrainConfig.
_MASI = {**RECOMMENDED_COMMON, **RECOMMENDED_TS, **RECOMMENDED_QTC}

SOURCES = ("simulate", "jrdb", "ethucy", "trajnet", "csv", "npz")
SPLITS = ("chronological", "random", "folders")
#: The most cluster members (n*) a config may ask for: every window holds n* member columns,
#: so a huge n* would only exhaust memory; far more people than any scene's cluster holds.
MAX_MEMBERS = 1_000
_DEVICE = re.compile(r"auto|cpu|cuda(:[0-9]+)?")

_SCENE = {
    "source": "simulate",  # one of SOURCES
    "path": None,  # file or folder (jrdb: dataset root)
    "sequence": None,  # jrdb sequence name
    "objects": None,  # TOML/JSON file of static key objects to add
    "fps": None,  # resample to this rate (None: keep the scene's own)
    "max_distance": None,  # jrdb: drop boxes farther than this from the robot (m)
    "include_robot": False,  # jrdb: add the robot as an agent
    "duration_s": 180.0,  # simulate: length of the café scene
    "people": 40,  # simulate: people arriving
    "warmup_s": 0.0,  # simulate: seconds simulated before the scene (not in it)
    "arrivals_until": 0.6,  # simulate: arrivals over this share of the simulated time
    "seed": 0,  # simulate: seed
}

DEFAULTS: dict[str, Any] = {
    "name": "masi-run",
    "seed": 0,
    "scene": dict(_SCENE),
    # Domain shift: train on `scene`, test on 100% of `test_scene` (empty table = off).
    "test_scene": {},
    "samples": {
        "radii": [1.2, 3.7],  # cluster radius R (m), the paper's R1 and R2
        "horizons_s": [3.2, 4.8],  # T_f in seconds, converted with the scene's fps
        "history_qtc": 10,  # T_h (steps) of F^QTC-4 / F^QTC-6 (paper: 10)
        "history_ts": 5,  # T_h (steps) of F^ts (paper: 5)
        "stride": 1,  # window starts every `stride` steps
        "max_members": 16,  # n*, at most MAX_MEMBERS (1,000); 0 = the largest cluster seen
        "membership": "history",  # "history" or "window" (see masi_fast.build_samples)
        # How coordinates become QTC symbols, for every label of the run (the true labels,
        # persistence, the labels of F^ts and constant velocity): "paper" or "qsrlib", the
        # metres of movement counted as 0 (QSRlib's quantisation_factor; a real tracker's
        # jitter needs a few cm per step) and q6's dead zone (radians of relative angle).
        "definition": "paper",
        "threshold": 0.0,
        "angle_threshold": 0.0,
    },
    "split": {
        # chronological | random | folders (scene.path/train, /val, /test)
        "how": "chronological",
        "fractions": [0.8, 0.1, 0.1],
    },
    "train": {
        # "masi" (recommended: the defaults below, their values from
        # masi_model.training.settings) or "paper" (the paper's settings for every key of
        # this table the config does not set: see PAPER_TRAIN).
        "preset": "masi",
        "frameworks": list(FRAMEWORKS),
        # start every experiment from the weights of another run directory's same experiment
        # (DIR/train/<experiment>/checkpoints/best.pt: pretraining, then fine-tuning); "" =
        # from scratch. Relative to the config file.
        "init": "",
        "epochs": 0,  # 0 = the preset's (masi 8 QTC, 12 ts; paper 120 QTC, 80 ts)
        "batch_size": 0,  # 0 = the preset's (masi 256; paper 10 QTC, 5 ts)
        "hidden": _MASI["hidden"],
        "embedding_dim": _MASI["embedding_dim"],
        "lr": _MASI["lr"],
        # constant | cosine (one-epoch warm-up, decay to 0)
        "lr_schedule": _MASI["lr_schedule"],
        "weight_decay": 0.0,
        "grad_clip": _MASI["grad_clip"],  # clip the gradient norm; 0 = off
        "max_batches_per_epoch": 0,  # 0 = no limit (a budget for quick runs)
        "max_time_s": 0.0,  # stop a training after this many seconds; 0 = no limit
        "max_val_samples": 0,  # validate on a fixed random subset of this size; 0 = all
        "patience": 0,  # early stopping on the selection score; 0 = off
        # the epoch kept: "metric" (the validation scores shown to the user, the untrained
        # model -- persistence / constant velocity -- a candidate) or "loss" (validation loss)
        "select": _MASI["select"],
        # select = "metric": a trained epoch must beat the untrained model by this many
        # standard errors of the per-window difference on one score (0 = any improvement)
        "select_margin": 2.0,
        # select = "metric", F^ts with the velocity rule, no init: each epoch also scored
        # with its correction to constant velocity scaled by these factors in (0, 1); the
        # best is its candidate; [] = off
        "shrink": list(_MASI["shrink"]),
        "mask_fake": _MASI["mask_fake"],  # leave fake series out of the loss
        # mirror half the samples (QTC labels relabelled)
        "augment_mirror": _MASI["augment_mirror"],
        "teacher_forcing": 0.0,
        # F^ts: output rule (none | position | velocity), input features (position |
        # motion), the ego's heading frame, random rotations, loss (rmse | l2) and the
        # cluster-membership term (weight, softness in metres; weight 0 = off)
        "residual": _MASI["residual"],
        "coord_features": _MASI["coord_features"],
        "heading_frame": _MASI["heading_frame"],
        # strangers (never within 1.2 m of the ego) scored with their own window's track
        "own_frame": _MASI["own_frame"],
        "augment_rotate": _MASI["augment_rotate"],
        "ts_loss": _MASI["ts_loss"],
        "membership_weight": _MASI["membership_weight"],
        "membership_tau": 0.3,
        # F^QTC: output layer dictionary | factored, logits start from "the last state
        # persists", decoding argmax | min_distance
        "output": _MASI["output"],
        "persistence_skip": _MASI["persistence_skip"],
        # ... and from the QTC states of constant velocity (the network weighs both)
        "velocity_skip": True,
        "decode": _MASI["decode"],
        "num_threads": 0,  # torch CPU threads while training; 0 = masi's default
        "device": "auto",  # auto (CUDA when present) | cpu | cuda | cuda:N
    },
    "report": {
        # Put the paper's published numbers beside ours: "table1" (café), "table2" (domain
        # shift) or "" (not a paper experiment).
        "paper_table": "",
        # Draw the test split's replay (replay/*.html, *.gif): the slowest part of a report.
        "replay": True,
    },
    "evaluate": {
        "baselines": True,  # constant velocity and QTC persistence beside the models
        "batch_size": 64,
        "max_samples": 0,  # 0 = the whole test split
    },
}


#: The paper's training settings (Sec. IV): what ``train.preset = "paper"`` puts in every key
#: of the ``train`` table that the config leaves out (epochs and batch 0 = the paper's values
#: per framework, 120 / 80 epochs and batch 10 / 5).
PAPER_TRAIN: dict[str, Any] = {
    "hidden": 256,
    "embedding_dim": 32,
    "lr": 1e-3,
    "lr_schedule": "constant",
    "grad_clip": 0.0,
    "mask_fake": False,
    "augment_mirror": False,
    "residual": "none",
    "coord_features": "position",
    "heading_frame": False,
    "own_frame": False,
    "augment_rotate": False,
    "ts_loss": "rmse",
    "membership_weight": 0.0,
    "persistence_skip": False,
    "velocity_skip": False,
    "decode": "argmax",
    "output": "dictionary",
    "select": "loss",
    "shrink": [],
}
PRESETS = ("masi", "paper")
