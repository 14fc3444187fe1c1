"""The standard-protocol bench's Social-GAN windows: the test windows of a run that hold more
than one fully present pedestrian (the published rows' loader drops the others)."""

from __future__ import annotations

from collections import Counter
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
pytestmark = pytest.mark.usefixtures("one_torch_thread")


def test_social_gan_windows_drop_the_lone_pedestrians(quick_demo, load_bench):
    from masi_model import config
    from masi_model.evaluation.baselines import ConstantVelocity
    from masi_model.evaluation.own_frame import window_ids
    from masi_model.evaluation.scoring import predict
    from masi_model.pipeline.datasets import datasets
    from masi_model.pipeline.experiments import planned
    from masi_model.rundir import RunDir

    cfg = config.load(quick_demo / "config.toml")
    run = RunDir(quick_demo)
    roles = run.load_scenes(cfg)
    exp = next(e for e in planned(cfg, roles, run.preprocess_record()) if e.framework == "ts")
    got = load_bench("ethucy_standard").social_gan_errors(quick_demo, exp.radius, exp.horizon_s)
    ds = datasets(cfg, roles, exp)["test"]
    win = window_ids(ds)
    pedestrians = Counter(zip(win.part.tolist(), win.start.tolist()))  # egos over a window
    keep = np.array([pedestrians[w] > 1 for w in zip(win.part.tolist(), win.start.tolist())])
    assert 0 < keep.sum() < len(keep) or keep.all()
    cv = predict(ConstantVelocity(), ds)
    err = np.linalg.norm(cv["pred_coords"][:, :, 0] - cv["true_coords"][:, :, 0], axis=-1)
    assert got["cv,1"] == pytest.approx((err[keep].mean(), err[keep, -1].mean(), keep.sum()))
    assert got["ts,1"][2] == keep.sum() and np.isfinite(got["ts,1"][:2]).all()
