"""``masi encode``: every pair's QTC of a scene file, written as indices, states or chains
(base install: numpy and masi_fast only).

Scene files are read by :func:`masi_model.pipeline.scenes.load_scene_file`, the loader of the
pipeline chosen by the file's suffix."""

from __future__ import annotations

import csv
import io
from pathlib import Path
from typing import Any

import numpy as np

import masi_fast
from masi_fast.atomic import atomic_writes

from .scenes import load_scene_file


def encode_scene(
    scene_path: str | Path,
    output: str | Path,
    variant: str,
    definition: str,
    threshold: float,
    *,
    distance_threshold: float = masi_fast.BC_DISTANCE_THRESHOLD,
    chains: bool = False,
    validate: bool = True,
    collapse: bool = True,
) -> Path:
    """Encode every ordered pair of a scene and write indices (.npz) or states (.csv); with
    ``chains``, also each pair's state chain (OUT.chains.csv or OUT.chains.json)."""
    out = Path(output)
    suffix = out.suffix.lower()
    if suffix not in (".npz", ".csv"):
        raise ValueError(f"output {out} must end in .npz or .csv")
    chains_path = out.with_name(f"{out.stem}.chains" + (".csv" if suffix == ".csv" else ".json"))
    for target in (out, chains_path) if chains else (out,):
        if Path(scene_path).exists() and target.exists() and target.samefile(scene_path):
            raise ValueError(
                f"output {target} is the scene file itself: write the QTC to another file"
            )
    scene = load_scene_file(scene_path)
    kw = {
        "definition": definition,
        "threshold": threshold,
        "distance_threshold": distance_threshold,
    }
    if suffix == ".npz":
        idx = masi_fast.encode_qtc_indices(scene.tracks, variant, **kw)

        def write(f: Any) -> None:
            np.savez_compressed(
                f,
                indices=idx,
                ids=np.asarray(scene.ids).astype(str),
                kinds=np.asarray(scene.kinds).astype(str),
                fps=np.float64(scene.fps),
                variant=np.str_(variant),
                definition=np.str_(definition),
                threshold=np.float64(threshold),
                distance_threshold=np.float64(distance_threshold),
            )

        outputs = [(out, write, True)]
    else:
        sym = masi_fast.encode_qtc(scene.tracks, variant, **kw)
        idx = masi_fast.qtc_index(sym, variant)
        m = sym.shape[-1]
        t, k, l = np.nonzero(sym[..., 0] != masi_fast.IMPOSSIBLE)
        ids = np.asarray(scene.ids).astype(str)
        buf = io.StringIO()
        rows_out = csv.writer(buf, lineterminator="\n")  # quotes ids holding "," or '"'
        rows_out.writerow(["frame", "time_s", "k", "l", *(f"q{i + 1}" for i in range(m))])
        times = np.asarray(scene.timestamps, dtype=float)
        rows = sym[t, k, l]
        for ti, ki, li, row in zip(t, k, l, rows):
            # QTC_BC far pairs have no q3, q4: empty cells.
            q = ["" if v == masi_fast.NO_SYMBOL else str(v) for v in row]
            rows_out.writerow([ti, f"{times[ti]:.6f}", ids[ki], ids[li], *q])
        text = buf.getvalue()
        outputs = [(out, lambda f: f.write(text), False)]
    if chains:  # written with the table in one step: never a new table beside old chains
        ch = masi_fast.qtc_chains(idx, variant, validate=validate, collapse=collapse)
        doc = masi_fast.chains.chains_text(
            ch, chains_path.suffix, ids=scene.ids, timestamps=scene.timestamps
        )
        outputs.append((chains_path, lambda f: f.write(doc), False))
    atomic_writes(outputs)
    print(f"encoded {scene.tracks.shape[1]} agents x {scene.tracks.shape[0]} steps -> {out}")
    if chains:
        pairs = int((ch.lengths > 0).sum())
        print(f"chains of {pairs} pairs ({len(ch.states)} states) -> {chains_path}")
    return out
