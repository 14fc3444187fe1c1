"""Hostile input lines on ``masi stream`` (issue: inputs that cannot break it): every line gets
exactly one answer, a bad line gets its error line and changes nothing, and nothing a line
holds ends the stream. Hypothesis feeds arbitrary text and JSON."""

from __future__ import annotations

import io
import json

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

pytest.importorskip("torch")

from masi_model.stream import Predictor, stream_lines  # noqa: E402
from masi_model.stream.inputs import MAX_ABS_COORD, MAX_ABS_TIME  # noqa: E402


def _cv() -> Predictor:
    return Predictor.constant_velocity(fps=10.0, radius=3.0, history=3, horizon_s=0.5, n_members=2)


def _frame(t: float, xs=(0.0, 1.0)) -> str:
    agents = [{"id": f"p{i}", "x": x + 0.1 * t, "y": 0.5 * i} for i, x in enumerate(xs)]
    return json.dumps({"t": t, "agents": agents})


def _answers(lines: list[str]) -> list[dict]:
    out = io.StringIO()
    stream_lines(_cv(), lines, out)
    return [json.loads(line) for line in out.getvalue().splitlines()]


GOOD = [_frame(0.1 * k) for k in range(1, 9)]

HOSTILE = [
    "[" * 100_000,  # RecursionError inside json
    json.dumps({"t": 1.7e18, "agents": []}),  # a nanosecond epoch clock
    json.dumps({"t": 1e308, "agents": []}),
    '{"t": 5, "agents": [{"id": "a", "x": 1e308, "y": 0}]}',
    '{"t": 5, "agents": [{"id": "a", "x": 2e6, "y": 0}]}',
    "",
    "   ",
    '{"t": 5, "agents": [{"id": "a\\u0000", "x": 1, "y": 0}]}',
    '{"t": 5, "agents": [{"id": "\\u0000", "x": 1, "y": 0}]}',
    '{"t": 5, "agents": [{"id": "a\\u001b[2J", "x": 1, "y": 0}]}',
]


@pytest.mark.parametrize("bad", HOSTILE)
def test_a_hostile_line_gets_one_error_line_and_changes_nothing(bad):
    lines = GOOD[:4] + [bad] + GOOD[4:]
    got = _answers(lines)
    assert len(got) == len(lines)  # one answer a line, blank lines included
    assert "error" in got[4] and got[4]["line"] == 5
    rest = [_timeless(g) for i, g in enumerate(got) if i != 4]
    assert rest == [_timeless(c) for c in _answers(GOOD)]


def _timeless(record: dict) -> dict:
    return {k: v for k, v in record.items() if k != "latency_ms"}


def test_the_bounds_are_named_in_the_errors():
    got = _answers([json.dumps({"t": 1.7e18, "agents": []})])
    assert f"{MAX_ABS_TIME:g}" in got[0]["error"]
    got = _answers(['{"t": 1, "agents": [{"id": "a", "x": 2e6, "y": 0}]}'])
    assert f"{MAX_ABS_COORD:g}" in got[0]["error"]
    got = _answers(['{"t": 1, "agents": [{"id": "a\\u0000", "x": 1, "y": 0}]}'])
    assert "control character" in got[0]["error"]
    got = _answers([""])
    assert "empty line" in got[0]["error"] and got[0]["t"] is None


def test_a_failure_while_predicting_is_that_lines_error(monkeypatch):
    p = _cv()
    calls = {"n": 0}
    real = p.predict

    def sometimes_fails():
        calls["n"] += 1
        if calls["n"] == 3:
            raise IndexError("boom")
        return real()

    monkeypatch.setattr(p, "predict", sometimes_fails)
    out = io.StringIO()
    stream_lines(p, GOOD, out)
    got = [json.loads(line) for line in out.getvalue().splitlines()]
    assert len(got) == len(GOOD)
    assert "IndexError: boom" in got[2]["error"] and "error" not in got[3]


_json = st.recursive(
    st.none() | st.booleans() | st.floats() | st.integers() | st.text(max_size=5),
    lambda kids: (
        st.lists(kids, max_size=3) | st.dictionaries(st.text(max_size=5), kids, max_size=3)
    ),
    max_leaves=10,
)
_agent = st.fixed_dictionaries(
    {"id": st.text(max_size=3) | st.integers(), "x": st.floats(), "y": st.floats()}
)
_frames = st.builds(
    lambda t, agents: json.dumps({"t": t, "agents": agents}),
    st.floats() | st.integers(),
    st.lists(_agent, max_size=4),
)


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.lists(st.text(max_size=30) | _json.map(json.dumps) | _frames, max_size=5), st.data())
def test_fuzz_one_answer_a_line_and_good_frames_unchanged(junk, data):
    """Arbitrary text and JSON among good frames: one answer a line, no exception escapes,
    and the good frames' answers equal those of a clean run."""
    lines = list(GOOD)
    where = []
    for j in junk:
        if "\n" in j or "\r" in j:
            j = j.replace("\n", " ").replace("\r", " ")
        k = data.draw(st.integers(0, len(lines)))
        lines.insert(k, j)
        where = [w + (w >= k) for w in where] + [k]
    out = io.StringIO()
    stream_lines(_cv(), lines, out)
    got = [json.loads(line) for line in out.getvalue().splitlines()]
    assert len(got) == len(lines)
    good = [g for i, g in enumerate(got) if i not in where]
    clean = _answers(GOOD)
    # A junk line that happens to be a valid frame is used like any frame: compare only
    # when every junk line was refused.
    if all("error" in got[w] for w in where):
        assert [_timeless(g) for g in good] == [_timeless(c) for c in clean]


def test_frames_beyond_the_agent_bound_are_refused():
    from masi_model.stream.inputs import MAX_AGENTS

    agents = [{"id": i, "x": i * 0.01, "y": 0.0} for i in range(MAX_AGENTS + 1)]
    got = _answers([json.dumps({"t": 1.0, "agents": agents})])
    assert f"at most {MAX_AGENTS} agents" in got[0]["error"]


@pytest.mark.parametrize(
    "command, says",
    [("stream", "the stream stopped"), ("train", "rerun the same command to resume")],
)
def test_ctrl_c_says_what_happens_next(monkeypatch, capsys, command, says):
    from masi_model import cli

    def interrupted(args):
        raise KeyboardInterrupt

    monkeypatch.setattr(cli, "_dispatch", interrupted)
    argv = {"stream": ["stream", "--model", "x"], "train": ["train", "--out", "x"]}[command]
    assert cli.main(argv) == 130
    err = capsys.readouterr().err
    assert says in err
    if command == "stream":
        assert "resume" not in err


@pytest.mark.parametrize("bad", ["\x00", "\x1f", "\x7f", "\x80", "\x9f"])
def test_ids_with_control_characters_are_refused_and_others_kept(bad):
    """C0, DEL and C1 anywhere in an id are refused; the characters just outside them are
    ids like any other."""
    from masi_model.stream.inputs import check_ids

    with pytest.raises(ValueError, match="control character"):
        check_ids(["ok", f"ped{bad}7"])
    assert check_ids([" ", "~", "\xa0", "é", "行人", 3]) == [" ", "~", "\xa0", "é", "行人", "3"]


def test_kinds_not_a_list_and_ragged_positions_are_named():
    """kinds=5 was "'int' object is not iterable", ragged rows numpy's "inhomogeneous shape"."""
    from masi_model.stream.inputs import check_kinds, check_positions

    with pytest.raises(TypeError, match="kinds must be a kind, a list of kinds or None, got int"):
        check_kinds(5, 2)
    with pytest.raises(ValueError, match=r"positions must have shape \(N, 2\) = \(2, 2\).*rows of"):
        check_positions([[1.0, 2.0], [3.0]], 2)
    assert check_kinds(iter(["person", "robot"]), 2) == ["person", "robot"]
