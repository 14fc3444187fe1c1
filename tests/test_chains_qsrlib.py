"""QTC_B, QTC_C and QTC_BC chains reproduce QSRlib's own expected files, state for state.

``../shared/data/qsrlib_vectors/qsrlib_tests/`` (README there) holds QSRlib's unit-test outputs
for ``qtcbs``, ``qtccs`` and ``qtcbcs`` on its worlds ``../dataN.csv``, for every combination of
``validate`` and ``no_collapse``, the 2.0 quantisation factor and two ``qsrs_for`` selections,
and the raw states of its human-robot sequence ``qtc.csv``. Each file is rebuilt here from
masi's chains, string for string and in QSRlib's order. The data1 and ``qtc.csv`` files ship
in ``tests/data`` (these checks always run); data2-4 are read from the shared data when it is
there.
"""

from __future__ import annotations

import csv
import json
import re
from pathlib import Path

import numpy as np
import pytest

import masi_fast
from test_qtc_qsrlib import load_world

VARIANT = {"qtcbs": "b", "qtccs": "c1", "qtcbcs": "bc"}
# File-name parameters -> (quantisation factor, validate, collapse, pairs or None for all).
MODES = {
    "defaults": (0.0, True, True, None),
    "q_factor_2p0": (2.0, True, True, None),
    "validate_nocollapse": (0.0, True, False, None),
    "validate_nonocollapse": (0.0, True, True, None),
    "novalidate_nocollapse": (0.0, False, False, None),
    "novalidate_nonocollapse": (0.0, False, True, None),
    # QSRlib's tests restrict `qsrs_for` to one ordered pair in each namespace.
    "qsrs_for_global_namespace": (0.0, True, True, [("o2", "o1")]),
    "qsrs_for_qsr_namespace": (0.0, True, True, [("o1", "o2")]),
}
NAME = re.compile(r"(data\d)_(qtcbs|qtccs|qtcbcs)_(\w+)\.txt")
SWAP = [1, 0, 3, 2]  # (k, l) -> (l, k): q1 <-> q2, q3 <-> q4
EXCERPT = Path(__file__).resolve().parent / "data" / "qsrlib_vectors" / "qsrlib_tests"
HUMAN_ROBOT = ["qtc.csv", "README.md"] + [f"{qsr}_nocollapse.txt" for qsr in sorted(VARIANT)]


@pytest.fixture(scope="module")
def tests_dir(shared_data: Path) -> Path:
    root = shared_data / "qsrlib_vectors" / "qsrlib_tests"
    if not root.is_dir():
        pytest.skip(f"no QSRlib test files at {root}")
    return root


def expected_files(root: Path) -> list[str]:
    return sorted(p.name for p in root.glob("data*_qtc*.txt"))


def test_excerpt_holds_data1_and_the_human_robot_files() -> None:
    # A missing file would turn its check below into a skip instead of a failure.
    assert expected_files(EXCERPT) == sorted(
        f"data1_{qsr}_{mode}.txt" for qsr in VARIANT for mode in MODES
    )
    assert (EXCERPT.parent / "data1.csv").is_file()
    for name in HUMAN_ROBOT:
        assert (EXCERPT / name).is_file(), name


def test_every_file_is_covered(tests_dir: Path) -> None:
    names = expected_files(tests_dir)
    # 3 relations x (8 data1 modes + defaults of data2..4).
    assert len(names) == 3 * (8 + 3)
    for name in names:
        match = NAME.fullmatch(name)
        assert match is not None and match[3] in MODES, name


def _root(name: str, request: pytest.FixtureRequest) -> Path:
    """The shipped excerpt holds data1 and the human-robot files; the rest is shared data."""
    return EXCERPT if (EXCERPT / name).is_file() else request.getfixturevalue("tests_dir")


def masi_lines(world: Path, qsr: str, mode: str) -> tuple[list[str], dict[tuple[str, str], int]]:
    """The file QSRlib would write, rebuilt from masi's chains; and the chain length per pair."""
    threshold, validate, collapse, only = MODES[mode]
    names, tracks = load_world(world)
    pairs = [(k, l) for k in names for l in names if k != l] if only is None else only
    cols = np.array([[names.index(k), names.index(l)] for k, l in pairs])
    indices = masi_fast.encode_qtc_indices(
        tracks, VARIANT[qsr], definition="qsrlib", threshold=threshold, pairs=cols
    )
    chains = masi_fast.qtc_chains(indices, VARIANT[qsr], validate=validate, collapse=collapse)
    strings = masi_fast.state_strings(chains.states, VARIANT[qsr])
    raw = not validate and not collapse
    entries = []
    for p, (k, l) in enumerate(pairs):
        span = chains.span(p)
        for pos, (s, first) in enumerate(zip(strings[span], chains.first[span].tolist())):
            # A raw state is stamped with the world row it moves to (rows stamped 1, 2, ...);
            # a validated or collapsed chain is renumbered 1, 2, ...
            stamp = float(first + 1) if raw else pos + 1
            entries.append((stamp, f"{k},{l}", f"{stamp},{k},{l},{{'{qsr}': '{s}'}}"))
    entries.sort(key=lambda e: (e[0], e[1]))
    lengths = {pair: int(n) for pair, n in zip(pairs, np.diff(chains.offsets))}
    return [e[2] for e in entries], lengths


@pytest.mark.parametrize("mode", sorted(MODES))
@pytest.mark.parametrize("qsr", sorted(VARIANT))
def test_data1_every_mode(request: pytest.FixtureRequest, qsr: str, mode: str) -> None:
    name = f"data1_{qsr}_{mode}.txt"
    root = _root(name, request)
    want = json.loads((root / name).read_text())
    got, lengths = masi_lines(root.parent / "data1.csv", qsr, mode)
    assert got == want
    assert sum(lengths.values()) == len(want) > 0


def test_data1_chain_lengths_as_documented(request: pytest.FixtureRequest) -> None:
    world = _root("data1_qtccs_defaults.txt", request).parent / "data1.csv"
    # QSRlib's README: data1 qtccs has 48 raw states per pair, 59 validated, 27 collapsed, 38
    # validated and collapsed.
    for mode, n in [
        ("novalidate_nocollapse", 48),
        ("validate_nocollapse", 59),
        ("novalidate_nonocollapse", 27),
        ("validate_nonocollapse", 38),
    ]:
        _, lengths = masi_lines(world, "qtccs", mode)
        assert set(lengths.values()) == {n}, mode


@pytest.mark.parametrize("data", ["data2", "data3", "data4"])
@pytest.mark.parametrize("qsr", sorted(VARIANT))
def test_random_worlds_defaults(tests_dir: Path, data: str, qsr: str) -> None:
    want = json.loads((tests_dir / f"{data}_{qsr}_defaults.txt").read_text())
    got, lengths = masi_lines(tests_dir.parent / f"{data}.csv", qsr, "defaults")
    assert len(got) == len(want)
    bad = [i for i, (a, b) in enumerate(zip(got, want)) if a != b]
    assert not bad, f"{len(bad)} of {len(want)} differ, first {got[bad[0]]!r} vs {want[bad[0]]!r}"
    # Validation makes these chains longer than the 9,999 steps.
    assert min(lengths.values()) > 9999


def human_robot(root: Path) -> np.ndarray:
    """(T, 2, 2) tracks of qtc.csv: agent 0 the human, agent 1 the robot."""
    with (root / "qtc.csv").open(newline="") as fh:
        rows = list(csv.DictReader(fh))
    assert {r["agent1"] for r in rows} == {"human"} and {r["agent2"] for r in rows} == {"robot"}
    xy = [[[float(r["x1"]), float(r["y1"])], [float(r["x2"]), float(r["y2"])]] for r in rows]
    return np.array(xy)


def qtc_csv_chains(
    root: Path, qsr: str, validate: bool, collapse: bool
) -> tuple[list[str], list[str]]:
    """(human, robot) and (robot, human) chains of qtc.csv in QSRlib notation, with the
    parameters of QSRlib's qtc_tester: quantisation 0.01, distance threshold 1.2."""
    indices = masi_fast.encode_qtc_indices(
        human_robot(root),
        VARIANT[qsr],
        definition="qsrlib",
        threshold=0.01,
        distance_threshold=1.2,
        pairs=[[0, 1], [1, 0]],
    )
    chains = masi_fast.qtc_chains(indices, VARIANT[qsr], validate=validate, collapse=collapse)
    strings = masi_fast.state_strings(chains.states, VARIANT[qsr])
    return strings[chains.span(0)], strings[chains.span(1)]


@pytest.mark.parametrize("qsr", sorted(VARIANT))
def test_human_robot_raw_states(request: pytest.FixtureRequest, qsr: str) -> None:
    root = _root(f"{qsr}_nocollapse.txt", request)
    want = [entry[qsr] for entry in json.loads((root / f"{qsr}_nocollapse.txt").read_text())]
    human_robot_chain, _ = qtc_csv_chains(root, qsr, validate=False, collapse=False)
    assert len(want) == 363
    assert human_robot_chain == want


def readme_chains(root: Path) -> dict[str, list[str]]:
    """The validated, collapsed (human, robot) chains that the README lists per relation."""
    text = (root / "README.md").read_text()
    out = {}
    for qsr in VARIANT:
        line = re.search(rf"^- {qsr}: (.*)$", text, flags=re.MULTILINE)
        assert line is not None, qsr
        out[qsr] = re.findall(r"`([-0+,]+)`", line[1])
    return out


@pytest.mark.parametrize("qsr", sorted(VARIANT))
def test_human_robot_validated_collapsed(request: pytest.FixtureRequest, qsr: str) -> None:
    root = _root("README.md", request)
    want = readme_chains(root)[qsr]
    assert len(want) == {"qtcbs": 5, "qtccs": 9, "qtcbcs": 9}[qsr]
    hr, rh = qtc_csv_chains(root, qsr, validate=True, collapse=True)
    assert hr == want
    swapped = [",".join(np.array(s.split(","))[SWAP[: len(s.split(","))]]) for s in want]
    assert rh == swapped
