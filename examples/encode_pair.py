"""Encode the QTC_C1 relation of a real pedestrian pair from ETH/UCY.

Usage: python examples/encode_pair.py [path/to/ethucy_file.txt]
(default: the excerpt of biwi_eth.txt shipped in ``tests/data/ethucy``, see its README; pass
``../shared/data/ethucy/all_data/biwi_eth.txt`` for the whole sequence)

Among the pairs of walking pedestrians that are in the scene together for 13 consecutive frames,
it picks the one that first approaches and then moves apart the most (an encounter), so that the
printed states change from "towards" (-) to "away" (+) rather than two people standing still.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

import masi_fast

STEPS = 12
SIGN = {-1: "-", 0: "0", 1: "+", masi_fast.IMPOSSIBLE: "x"}


DEFAULT = Path(__file__).resolve().parents[1] / "tests" / "data" / "ethucy" / "biwi_eth_excerpt.txt"


def load_scene(path: Path) -> tuple[np.ndarray, np.ndarray]:
    """(T, N, 2) tracks of a whitespace file of rows ``frame id x y`` (NaN where absent)."""
    rows = np.loadtxt(path)
    frames, ids = np.unique(rows[:, 0]), np.unique(rows[:, 1])
    tracks = np.full((frames.size, ids.size, 2), np.nan)
    tracks[np.searchsorted(frames, rows[:, 0]), np.searchsorted(ids, rows[:, 1])] = rows[:, 2:4]
    return tracks, ids


def encounter(tracks: np.ndarray) -> tuple[int, int, int]:
    """(k, l, first frame) of the walking pair that approaches and then recedes the most."""
    present = ~np.isnan(tracks[..., 0])
    # Windows of STEPS + 1 consecutive frames in which an agent is present throughout.
    window = np.lib.stride_tricks.sliding_window_view(present, STEPS + 1, axis=0).all(-1)
    best = (0.0, -1, -1, -1)
    for start in np.flatnonzero(window.sum(1) >= 2):
        agents = np.flatnonzero(window[start])
        clip = tracks[start : start + STEPS + 1][:, agents]  # (STEPS + 1, n, 2)
        step = np.linalg.norm(np.diff(clip, axis=0), axis=-1).mean(0)  # metres per frame
        gap = np.linalg.norm(clip[:, :, None] - clip[:, None, :], axis=-1)  # (STEPS + 1, n, n)
        closest = gap.min(0)
        score = (gap[0] - closest) + (gap[-1] - closest)
        walking = (step[:, None] > 0.3) & (step[None, :] > 0.3)
        score = np.where(walking & ~np.eye(agents.size, dtype=bool), score, 0.0)
        k, l = np.unravel_index(np.argmax(score), score.shape)
        if score[k, l] > best[0]:
            best = (float(score[k, l]), int(agents[k]), int(agents[l]), int(start))
    if best[1] < 0:
        sys.exit(f"no two walking pedestrians share {STEPS + 1} consecutive frames")
    return best[1], best[2], best[3]


def main() -> None:
    path = Path(sys.argv[1]) if len(sys.argv) > 1 else DEFAULT
    if not path.exists():
        sys.exit(f"no ETH/UCY file at {path}; pass one as the first argument")
    tracks, ids = load_scene(path)
    k, l, start = encounter(tracks)
    pair = tracks[start : start + STEPS + 1][:, [k, l]]
    symbols = masi_fast.encode_qtc(pair, "c1", pairs=[[0, 1]])[:, 0]
    indices = masi_fast.qtc_index(symbols)
    print(
        f"{path.name}: pedestrians {ids[k]:g} (k) and {ids[l]:g} (l), "
        f"scene steps {start}..{start + STEPS} (2.5 fps)\n"
        "QTC_C1 = (k towards/away, l towards/away, k left/right, l left/right)"
    )
    for t in range(1, len(pair)):
        state = "".join(SIGN[int(q)] for q in symbols[t])
        gap = float(np.hypot(*(pair[t, 0] - pair[t, 1])))
        print(f"  step {t:2d}: ({state})  index {int(indices[t]):2d}   distance {gap:5.2f} m")


if __name__ == "__main__":
    main()
