"""``benches/reproduce_pretrained.py``'s rules for "the same file": a checkpoint is the same when
every weight is identical and its settings differ only in keys added since the set was made, at
the values it was made with; a config is the same wherever its copy lies."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest

torch = pytest.importorskip("torch")

from masi_model import pretrained  # noqa: E402
from masi_model.training.checkpoints import load_checkpoint  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
SHIPPED = pretrained.resolve("pretrained:ethucy")
CK = SHIPPED / "train" / "qtc4_R1.2_T4.8" / "checkpoints" / "best.pt"


def _copy(tmp_path: Path, change) -> dict:
    """The shipped checkpoint changed, written and loaded back as the bench loads it."""
    ck = torch.load(CK, weights_only=True)
    change(ck)
    out = tmp_path / "best.pt"
    torch.save(ck, out)
    return load_checkpoint(out)


def _newer(ck):  # what today's code writes beside the set's keys
    ck["config"] = {**ck["config"], "own_frame": False, "shrink": ()}
    ck["model_args"] = {**ck["model_args"], "own_frame": False}


def test_a_checkpoint_with_newer_keys_at_the_sets_values_is_the_same(tmp_path, load_bench):
    bench = load_bench("reproduce_pretrained")
    got = bench._same_checkpoint(load_checkpoint(CK), _copy(tmp_path, _newer))
    assert got is not None and "train.own_frame" in got and "model.own_frame" in got
    assert bench._same_checkpoint(load_checkpoint(CK), load_checkpoint(CK)) == (
        "every weight identical"
    )


@pytest.mark.parametrize(
    "change",
    [
        lambda ck: ck["model"]["v_y.bias"].add_(1e-7),  # one weight, in its last digits
        lambda ck: ck.update(epoch=ck["epoch"] + 1),
        lambda ck: ck["model_args"].update(own_frame=True),  # a newer key at another value
        lambda ck: ck["config"].update(lr=ck["config"]["lr"] * 2),
        lambda ck: ck["config"].update(brand_new=1),  # a key the rule does not know
    ],
)
def test_a_checkpoint_that_differs_is_not(tmp_path, change, load_bench):
    def both(ck):
        _newer(ck)
        change(ck)

    assert (
        load_bench("reproduce_pretrained")._same_checkpoint(
            load_checkpoint(CK), _copy(tmp_path, both)
        )
        is None
    )


def test_a_config_is_compared_wherever_its_copy_lies(tmp_path, load_bench):
    bench = load_bench("reproduce_pretrained")
    copy = tmp_path / "elsewhere" / "config.toml"
    copy.parent.mkdir()
    shutil.copy(SHIPPED / "config.toml", copy)
    assert bench._settings(copy) == bench._settings(SHIPPED / "config.toml")
    text = copy.read_text().replace("seed = 0", "seed = 1", 1)
    copy.write_text(text)
    assert bench._settings(copy) != bench._settings(SHIPPED / "config.toml")
    # a copy reached through a link (macOS's /var -> /private/var) is the same file
    shutil.copy(SHIPPED / "config.toml", copy)
    (tmp_path / "link").symlink_to(copy.parent, target_is_directory=True)
    linked = tmp_path / "link" / "config.toml"
    assert bench._settings(linked) == bench._settings(SHIPPED / "config.toml")


def test_summaries_compare_scores_to_a_tolerance_and_the_rest_exactly(tmp_path, load_bench):
    import json

    bench = load_bench("reproduce_pretrained")
    shipped = SHIPPED / "train" / "ts_R1.2_T4.8" / "train_metrics.json"
    summary = json.loads(shipped.read_text())["summary"]

    def write(change) -> Path:
        new = json.loads(json.dumps(summary))
        new.update(train_time_s=1.0, shrink=1.0)  # timings, and a field newer than the set
        change(new)
        out = tmp_path / "train_metrics.json"
        out.write_text(json.dumps({"summary": new}))
        return out

    def nudge(rel):
        def change(s):
            s["best_scores"] = {k: v * (1 + rel) for k, v in s["best_scores"].items()}

        return change

    got = bench._same_summary(shipped, write(nudge(1e-8)))
    assert got is not None and "best_scores within" in got and "shrink" in got
    assert bench._same_summary(shipped, write(nudge(1e-3))) is None
    assert bench._same_summary(shipped, write(lambda s: s.update(best_epoch=99))) is None

    def one_null(s):  # a NaN score, written by JSON as null, on one side only
        s["best_scores"] = {**s["best_scores"], next(iter(s["best_scores"])): None}

    assert bench._same_summary(shipped, write(one_null)) is None
