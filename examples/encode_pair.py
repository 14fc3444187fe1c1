"""Encode the QTC_C1 relation of a real pedestrian pair from ETH/UCY.

Usage: python examples/encode_pair.py [path/to/ethucy_file.txt]
(default: ../shared/data/ethucy/all_data/biwi_eth.txt)
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

import masi_fast


def load_pair(path: Path) -> tuple[np.ndarray, tuple[int, int]]:
    """The two pedestrians that share the most frames, as (T, 2, 2) tracks."""
    rows = np.loadtxt(path)
    frames = np.unique(rows[:, 0])
    ids = np.unique(rows[:, 1])
    tracks = np.full((frames.size, ids.size, 2), np.nan)
    tracks[np.searchsorted(frames, rows[:, 0]), np.searchsorted(ids, rows[:, 1])] = rows[:, 2:4]
    present = ~np.isnan(tracks[..., 0])
    shared = present.T.astype(np.int64) @ present.astype(np.int64)
    np.fill_diagonal(shared, 0)
    k, l = np.unravel_index(np.argmax(shared), shared.shape)
    both = present[:, k] & present[:, l]
    return tracks[both][:, [k, l]], (int(ids[k]), int(ids[l]))


def main() -> None:
    default = Path(__file__).resolve().parents[2] / "shared/data/ethucy/all_data/biwi_eth.txt"
    path = Path(sys.argv[1]) if len(sys.argv) > 1 else default
    if not path.exists():
        sys.exit(f"no ETH/UCY file at {path}; pass one as the first argument")
    pair, (a, b) = load_pair(path)
    symbols = masi_fast.encode_qtc(pair, "c1", pairs=[[0, 1]])[:, 0]
    indices = masi_fast.qtc_index(symbols)
    sign = {-1: "-", 0: "0", 1: "+", 10: "x"}
    print(f"{path.name}: pedestrians {a} and {b}, {len(pair)} shared frames (2.5 fps)")
    for t in range(1, min(len(pair), 13)):
        state = "".join(sign[int(q)] for q in symbols[t])
        print(f"  step {t:2d}: QTC_C1 ({state})  index {int(indices[t]):2d}")


if __name__ == "__main__":
    main()
