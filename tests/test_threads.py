"""The CPU thread default and the starvation warning of the training progress."""

from __future__ import annotations

import time

import pytest
import torch

import masi_model.training.loop as train_mod
from masi_model.training import TrainConfig, fit
from masi_model.training.threads import default_threads, starvation_warning, usable_cores
from masi_model.windows.synthetic import SyntheticClusters

pytestmark = pytest.mark.usefixtures("one_torch_thread")


def test_default_threads_leaves_half_the_cores():
    assert [default_threads(n) for n in (1, 2, 3, 4, 6, 16, 64)] == [1, 1, 1, 2, 3, 4, 4]
    assert default_threads() == default_threads(usable_cores())
    assert 1 <= usable_cores() <= (__import__("os").cpu_count() or 1)
    with pytest.raises(ValueError, match="cores"):
        default_threads(0)


def test_starvation_warning():
    # A process that kept its threads busy: nothing to say.
    assert starvation_warning(10.0, 19.0, 2, cores=2) is None
    assert starvation_warning(10.0, 7.0, 1, cores=2) is None
    # Two threads that got 1.1 cores between them.
    msg = starvation_warning(10.0, 11.0, 2, cores=2)
    assert msg == (
        "training is CPU-starved: this process got 0.55 of its 2 threads' time -- another "
        "process shares the cores; set train.num_threads = 1 or stop it"
    )
    msg = starvation_warning(10.0, 11.0, 2, cores=2, min_share=0.5)
    assert msg is None
    one = starvation_warning(10.0, 4.0, 1, cores=2)
    assert "0.40 of its 1 thread's time" in one and "num_threads" not in one
    over = starvation_warning(10.0, 20.0, 8, cores=2)
    assert "8 threads on 2 cores" in over and "train.num_threads = 1" in over
    # Too short to tell, or no time at all.
    assert starvation_warning(0.5, 0.0, 2, cores=2) is None
    assert starvation_warning(0.0, 0.0, 2, cores=2) is None
    with pytest.raises(ValueError, match="threads"):
        starvation_warning(10.0, 1.0, 0)


def test_a_starved_epoch_says_so(tmp_path, monkeypatch, capsys):
    ds = SyntheticClusters(8, "qtc4", history=3, future=2, n_members=2)
    cfg = TrainConfig(
        framework="QTC-4", batch_size=4, epochs=1, hidden=8, embedding_dim=4, device="cpu"
    )
    # The epoch is short: judge it anyway, and pretend the process got no CPU at all.
    real = train_mod.starvation_warning
    monkeypatch.setattr(
        train_mod, "starvation_warning", lambda w, c, n: real(w, c, n, min_wall_s=0.0)
    )
    monkeypatch.setattr(time, "process_time", lambda: 0.0)
    fit(cfg, ds, None, tmp_path / "starved")
    out = capsys.readouterr()
    assert "QTC-4 epoch 1/1: training is CPU-starved: this process got 0.00 of its 1" in out.out
    # Without progress output, nothing is printed.
    fit(TrainConfig(**dict(cfg.to_dict(), progress=False)), ds, None, tmp_path / "quiet")
    assert "starved" not in capsys.readouterr().out
    assert torch.get_num_threads() == 1
