"""Zero-shot scores: a trained run (or a shipped set, ``pretrained:<name>``) on a scene file it
never saw, every window of the scene a test window, beside the baselines
(``masi evaluate --model M --scene FILE``)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from masi_fast.atomic import write_json


def zero_shot(
    source: str | Path,
    scene_file: str | Path,
    *,
    out: str | Path | None = None,
    batch_size: int = 64,
    baselines: bool = True,
) -> list[dict[str, Any]]:
    """Score every experiment of the run ``source`` on the whole scene ``scene_file`` (any file
    the loaders read: .txt ETH/UCY, .csv, .ndjson, .npz), resampled to the run's frame rate,
    with the run's windows (T_h, T_f, n*), QTC options and key objects left out (the new
    place has its own). Returns the entries (one per model and baseline, as
    :func:`masi_model.evaluation.evaluate`), also written to ``out/zero_shot.json`` when
    given (never a run's own ``metrics.json``).
    """
    from ..evaluation import evaluate
    from ..frameworks import get_framework
    from ..pretrained import resolve
    from ..rundir import RunDir
    from ..windows.build import cluster_dataset
    from . import samples as smp
    from .evaluation import baseline_of
    from .experiments import Experiment
    from .scenes import load_scene_file

    if out is not None and Path(out).exists() and not Path(out).is_dir():
        raise NotADirectoryError(f"--out {out} is a file: give a folder for zero_shot.json")
    if out is not None:
        _check_earlier(Path(out) / "zero_shot.json", str(source), str(scene_file))
    path = resolve(source)
    if not (path / "config.toml").is_file():
        from ..pretrained import PREFIX, available

        ships = ", ".join(PREFIX + n for n in available()) or "none"
        raise FileNotFoundError(
            f"--model {source}: not a trained run directory (no {path / 'config.toml'}) nor a "
            f"shipped set (masi ships: {ships})"
        )
    run = RunDir(path)
    cfg = run.saved_config()
    record = run.preprocess_record()
    if record is None:
        raise FileNotFoundError(f"{run.path} is not a trained run directory (no preprocess.json)")
    fps = float(record["fps"])
    scene = load_scene_file(scene_file)
    if abs(float(scene.fps) - fps) > 1e-9:
        scene = scene.resample(fps)
    options = cfg.samples.qtc_options()
    results: list[dict[str, Any]] = []
    for entry in record["experiments"]:
        exp = Experiment.from_record(entry)
        found = smp.build(cfg, scene, exp.radius, exp.history, exp.future, exp.n_members)
        if found is None or len(found) == 0:
            continue
        kind = get_framework(exp.framework).key
        model = run.load_model(cfg, exp.key)
        prior = bool(getattr(model, "velocity_skip", False))
        test = cluster_dataset(kind, scene.tracks, found, options=options, velocity_prior=prior)
        entries = evaluate(model, test, batch_size=batch_size, fps=fps)
        if baselines:  # cv,1 / cv,2 beside F^ts, persist,1 / persist,2 beside F^QTC
            entries += evaluate(baseline_of(exp), test, batch_size=batch_size, fps=fps)
        for e in entries:
            e.update(radius_m=exp.radius, horizon_s=exp.horizon_s, test_on="zero-shot")
        results.extend(entries)
    if not results:
        raise ValueError(
            f"{scene_file}: no window of the run's experiments fits the scene "
            f"({scene.tracks.shape[0]} steps at {fps:g} fps)"
        )
    if out is not None:
        write_json(
            Path(out) / "zero_shot.json",
            {"model": str(source), "scene": str(scene_file), "fps": fps, "results": results},
        )
    return results


def _check_earlier(path: Path, model: str, scene: str) -> None:
    """Refuse to replace a zero_shot.json of another model or scene (or one that is not
    masi's): a second zero-shot into the same folder replaced the first one's scores."""
    if not path.exists():
        return
    import json

    try:
        earlier = json.loads(path.read_text())
        same = [earlier.get("model"), earlier.get("scene")] == [model, scene]
    except (OSError, ValueError, AttributeError):
        same = False
    if not same:
        raise FileExistsError(
            f"{path} holds other zero-shot scores (or is not masi's): give another --out, "
            "or delete it"
        )


def table(results: list[dict[str, Any]]) -> str:
    """The entries as a Markdown table (μ(d_QTC), ego ADE / FDE where there are coordinates)."""
    lines = [
        "| framework | R | T_f | d_QTC mean | ego ADE | ego FDE | samples |",
        "|---|---|---|---|---|---|---|",
    ]

    def num(v: Any) -> str:
        return "–" if v is None else f"{float(v):.3f}"

    for e in results:
        lines.append(
            f"| {e['framework']} | {e['radius_m']:g} m | {e['horizon_s']:g} s | "
            f"{num(e.get('d_qtc_mean'))} | {num(e.get('ade_ego'))} | {num(e.get('fde_ego'))} | "
            f"{e.get('samples', '–')} |"
        )
    return "\n".join(lines)


def from_cli(model: str | None, scene: str | None, out: str | None, config: str | None) -> str:
    """``masi evaluate --model M --scene FILE [--out DIR]``: the table it prints."""
    if not (model and scene):
        raise ValueError("a zero-shot score needs both --model and --scene")
    if config:
        raise ValueError("--config is not used with --model: the model's run carries its own")
    return table(zero_shot(model, scene, out=out))


__all__ = ["from_cli", "table", "zero_shot"]
