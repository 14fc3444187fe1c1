"""``definition="qsrlib"`` reproduces STRANDS QSRlib's own ``qtccs`` test vectors, state by state.

See ``../shared/data/qsrlib_vectors/README.md``: ``dataN.csv`` are QSRlib's test worlds and
``dataN_qtccs_qXpY.csv`` the raw states (t, k, l, q1..q4) QSRlib computed with quantisation
factor X.Y, which masi takes as ``threshold``. The data1 files ship in ``tests/data`` (these
checks always run); data2-4 (240,000 states) are read from ``../shared/data`` when it is there.
"""

from __future__ import annotations

import ast
import csv
import json
import re
from pathlib import Path

import numpy as np
import pytest

import masi_fast

EXCERPT = Path(__file__).resolve().parent / "data" / "qsrlib_vectors"

EXPECTED = re.compile(r"(data\d+)_qtccs_q(\d+)p(\d+)\.csv")
SIGN = {"-": -1, "0": 0, "+": 1}


def load_world(path: Path) -> tuple[list[str], np.ndarray]:
    """Object names and (T, N, 2) positions of a QSRlib world CSV (o1,x1,y1[,w1,l1],o2,...)."""
    with path.open(newline="") as fh:
        rows = list(csv.reader(fh))
    header = rows[0]
    columns = [i for i, name in enumerate(header) if re.fullmatch(r"o\d+", name)]
    names = [rows[1][i] for i in columns]
    for row in rows[1:]:
        assert [row[i] for i in columns] == names, "objects must keep their columns"
    tracks = np.array(
        [[[float(row[i + 1]), float(row[i + 2])] for i in columns] for row in rows[1:]]
    )
    return names, tracks


def vector_files(root: Path) -> list[Path]:
    return sorted(p for p in root.glob("data*_qtccs_q*.csv") if EXPECTED.fullmatch(p.name))


@pytest.fixture(scope="module")
def vectors(shared_data: Path) -> Path:
    root = shared_data / "qsrlib_vectors"
    if not root.is_dir():
        pytest.skip(f"no QSRlib vectors at {root}")
    return root


def _root(name: str, request: pytest.FixtureRequest) -> Path:
    """The shipped excerpt holds data1; the other worlds come from the shared data."""
    return EXCERPT if (EXCERPT / name).is_file() else request.getfixturevalue("vectors")


def test_excerpt_holds_data1() -> None:
    assert [p.name for p in vector_files(EXCERPT)] == [
        "data1_qtccs_q0p0.csv",
        "data1_qtccs_q2p0.csv",
    ]


def test_all_vector_files_present(vectors: Path) -> None:
    names = {p.name for p in vector_files(vectors)}
    # The README lists these six; a missing one would silently shrink the check below.
    assert {
        "data1_qtccs_q0p0.csv",
        "data1_qtccs_q2p0.csv",
        "data2_qtccs_q0p0.csv",
        "data3_qtccs_q0p0.csv",
        "data4_qtccs_q0p0.csv",
        "data4_qtccs_q2p0.csv",
    } <= names


@pytest.mark.parametrize(
    "name",
    [
        "data1_qtccs_q0p0.csv",
        "data1_qtccs_q2p0.csv",
        "data2_qtccs_q0p0.csv",
        "data3_qtccs_q0p0.csv",
        "data4_qtccs_q0p0.csv",
        "data4_qtccs_q2p0.csv",
    ],
)
def test_reproduces_every_qsrlib_state(request: pytest.FixtureRequest, name: str) -> None:
    vectors = _root(name, request)
    expected_path = vectors / name
    match = EXPECTED.fullmatch(name)
    assert match is not None
    threshold = float(f"{match[2]}.{match[3]}")
    names, tracks = load_world(vectors / f"{match[1]}.csv")
    symbols = masi_fast.encode_qtc(tracks, "c1", definition="qsrlib", threshold=threshold)
    indices = masi_fast.encode_qtc_indices(tracks, "c1", definition="qsrlib", threshold=threshold)

    with expected_path.open(newline="") as fh:
        rows = list(csv.DictReader(fh))
    t = np.array([int(r["t"]) for r in rows])
    k = np.array([names.index(r["k"]) for r in rows])
    l = np.array([names.index(r["l"]) for r in rows])
    want = np.array([[int(r[f"q{i}"]) for i in range(1, 5)] for r in rows], dtype=np.int8)

    # Every ordered pair of every step is listed exactly once.
    n = len(names)
    assert len(rows) == (tracks.shape[0] - 1) * n * (n - 1)
    got = symbols[t, k, l]
    mismatches = np.flatnonzero((got != want).any(axis=1))
    assert mismatches.size == 0, (
        f"{mismatches.size} of {len(rows)} states differ, first at row {mismatches[0] + 2}: "
        f"t={t[mismatches[0]]} ({rows[mismatches[0]]['k']}, {rows[mismatches[0]]['l']}) "
        f"want {want[mismatches[0]].tolist()} got {got[mismatches[0]].tolist()}"
    )
    np.testing.assert_array_equal(indices[t, k, l], masi_fast.qtc_index(want))
    # Non-trivial data: without quantisation every symbol takes both signs somewhere; with it,
    # some states are still non-zero.
    if threshold == 0.0:
        for q in range(4):
            assert {-1, 1} <= set(np.unique(want[:, q]).tolist())
    else:
        assert (want != 0).any() and (want == 0).any()


def test_original_qsrlib_json() -> None:
    path = EXCERPT / "qsrlib_original_data1_qtccs_novalidate_nocollapse.json"
    names, tracks = load_world(EXCERPT / "data1.csv")
    symbols = masi_fast.encode_qtc(tracks, "c1", definition="qsrlib")
    entries = json.loads(path.read_text())
    assert len(entries) == (tracks.shape[0] - 1) * 2
    for entry in entries:
        stamp, k, l, rel = entry.split(",", 3)
        want = [SIGN[s] for s in ast.literal_eval(rel)["qtccs"].split(",")]
        t = int(float(stamp)) - 1  # QSRlib stamps are 1-based
        assert symbols[t, names.index(k), names.index(l)].tolist() == want, entry
