"""Run reports: metrics.json / metrics.csv and report.md in the paper's table layout.

Needs neither torch nor matplotlib: it reads the list of result entries that evaluation wrote.
"""

from __future__ import annotations

import csv
import io
import math
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Any

from masi_fast.arguments import is_finite_number
from masi_fast.atomic import write_json, write_text

# Row order of the paper's tables, then our baselines.
RESULT_ORDER = ("QTC-6", "QTC-4", "ts,1", "ts,2", "cv,1", "cv,2", "persist,1", "persist,2")
LABELS = {
    "QTC-6": "F^QTC-6",
    "QTC-4": "F^QTC-4",
    "ts,1": "F^ts,1",
    "ts,2": "F^ts,2",
    "cv,1": "const. velocity, C1",
    "cv,2": "const. velocity, C2",
    "persist,1": "QTC persistence, C1",
    "persist,2": "QTC persistence, C2",
}

# The paper's published (mu, sigma) of d_QTC. Table I, café, 10% test set:
# {(result, horizon_s): {radius_m: (mu, sigma)}}.
PAPER_TABLE1 = {
    ("QTC-6", 3.2): {1.2: (1.772, 3.568), 3.7: (3.064, 3.851)},
    ("QTC-4", 3.2): {1.2: (7.545, 4.067), 3.7: (3.0, 3.857)},
    ("ts,1", 3.2): {1.2: (0.464, 0.22), 3.7: (0.32, 0.16)},
    ("ts,2", 3.2): {1.2: (0.68, 0.166), 3.7: (0.638, 0.11)},
    ("QTC-6", 4.8): {1.2: (3.44, 4.4), 3.7: (3.46, 4.0)},
    ("QTC-4", 4.8): {1.2: (7.61, 4.057), 3.7: (3.8, 4.18)},
    ("ts,1", 4.8): {1.2: (3.0, 1.254), 3.7: (0.25, 0.18)},
    ("ts,2", 4.8): {1.2: (0.644, 0.146), 3.7: (0.55, 0.13)},
}
# Table II, R = 1.2 m: {(result, horizon_s): {"split": PS-2 10%, "shift": PS-1 100%}}.
PAPER_TABLE2 = {
    ("QTC-6", 3.2): {"split": (1.78, 3.558), "shift": (0.77, 0.26)},
    ("QTC-4", 3.2): {"split": (7.34, 4.08), "shift": (1.3, 1.86)},
    ("ts,1", 3.2): {"split": (0.49, 0.217), "shift": (0.43, 0.22)},
    ("ts,2", 3.2): {"split": (0.715, 0.17), "shift": (0.7, 0.17)},
    ("QTC-6", 4.8): {"split": (2.098, 3.81), "shift": (0.84, 0.26)},
    ("QTC-4", 4.8): {"split": (8.018, 3.7), "shift": (1.27, 1.92)},
    ("ts,1", 4.8): {"split": (0.297, 0.21), "shift": (0.35, 0.22)},
    ("ts,2", 4.8): {"split": (0.547, 0.137), "shift": (0.6, 0.15)},
}

CSV_COLUMNS = (
    "framework",
    "horizon_s",
    "radius_m",
    "test_on",
    "d_qtc_mean",
    "d_qtc_std",
    "d_qtc_masked_mean",
    "d_qtc_masked_std",
    "accuracy",
    "ade_ego",
    "fde_ego",
    "ade_members",
    "fde_members",
    "samples",
    "latency_ms_per_sample",
    "latency_ms_per_batch",
    "train_time_s",
)


def _order(entry: dict[str, Any]) -> tuple:
    fw = entry["framework"]
    rank = RESULT_ORDER.index(fw) if fw in RESULT_ORDER else len(RESULT_ORDER)
    return (entry["horizon_s"], rank, entry["radius_m"], entry.get("test_on", "split"))


def write_metrics(out_dir: str | Path, results: Sequence[dict[str, Any]], **extra: Any) -> None:
    """Write ``metrics.json`` ({"results": [...], **extra}) and ``metrics.csv`` atomically."""
    out = Path(out_dir)
    ordered = sorted(results, key=_order)
    write_json(out / "metrics.json", {"results": ordered, **extra})
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=CSV_COLUMNS, extrasaction="ignore", lineterminator="\n")
    writer.writeheader()
    for entry in ordered:
        writer.writerow({k: _fmt_csv(entry.get(k)) for k in CSV_COLUMNS})
    write_text(out / "metrics.csv", buf.getvalue())


def _fmt_csv(value: Any) -> Any:
    if isinstance(value, float):
        return "" if math.isnan(value) else repr(value)
    return "" if value is None else value


def _num(value: Any, digits: int = 3) -> str:
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return "–"
    return f"{value:.{digits}f}"


#: Column order of the test sets: the in-domain split first, as Table II has it.
_TEST_ORDER = {"split": 0, "shift": 1}


def _columns(results: Iterable[dict[str, Any]]) -> list[tuple[float, str]]:
    cols = {(e["radius_m"], e.get("test_on", "split")) for e in results}
    return sorted(cols, key=lambda c: (c[0], _TEST_ORDER.get(c[1], 2), c[1]))


def _paper_value(table: str, entry_key: tuple, column: tuple[float, str]) -> tuple | None:
    radius, test_on = column
    if table == "table1" and test_on == "split":  # Table I is the café's own test split
        return PAPER_TABLE1.get(entry_key, {}).get(radius)
    if table == "table2" and radius == 1.2:
        return PAPER_TABLE2.get(entry_key, {}).get(test_on)
    return None


def markdown_table(results: Sequence[dict[str, Any]], *, paper_table: str = "") -> str:
    """The paper's layout: a row per (framework, horizon), mu and sigma of d_QTC per column.

    Columns are (radius, test set); the best mu and the best sigma of each column within a
    horizon are in bold. With ``paper_table`` the published numbers follow in brackets.
    """
    if not results:
        return "_no results_\n"
    columns = _columns(results)
    index = {
        (e["framework"], e["horizon_s"], e["radius_m"], e.get("test_on", "split")): e
        for e in results
    }
    horizons = sorted({e["horizon_s"] for e in results})
    names = [n for n in RESULT_ORDER if any(e["framework"] == n for e in results)]
    names += sorted({e["framework"] for e in results} - set(names))

    def col_title(c: tuple[float, str]) -> str:
        where = "test split" if c[1] == "split" else "domain shift (100%)"
        return f"R = {c[0]:g} m, {where}"

    head = ["framework (T_f)"]
    for c in columns:
        head += [f"μ ({col_title(c)})", f"σ ({col_title(c)})"]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for h in horizons:
        best: dict[tuple, tuple[float, float]] = {}
        for c in columns:
            vals = [index.get((n, h, *c)) for n in names]
            mus = [v["d_qtc_mean"] for v in vals if v and is_finite_number(v["d_qtc_mean"])]
            sds = [v["d_qtc_std"] for v in vals if v and is_finite_number(v["d_qtc_std"])]
            best[c] = (min(mus, default=math.nan), min(sds, default=math.nan))
        for n in names:
            row = [f"{LABELS.get(n, n)} ({h:g} s)"]
            if not any((n, h, *c) in index for c in columns):
                continue
            for c in columns:
                e = index.get((n, h, *c))
                paper = _paper_value(paper_table, (n, h), c) if paper_table else None
                for k, key in enumerate(("d_qtc_mean", "d_qtc_std")):
                    if e is None:
                        cell = "–"
                    else:
                        cell = _num(e[key])
                        if is_finite_number(e[key]) and e[key] == best[c][k]:
                            cell = f"**{cell}**"
                    if paper is not None:
                        cell += f" [{paper[k]:g}]"
                    row.append(cell)
            lines.append("| " + " | ".join(row) + " |")
    return "\n".join(lines) + "\n"


def detail_table(results: Sequence[dict[str, Any]]) -> str:
    """Masked d_QTC, accuracy, ADE/FDE, sample counts and latency for every entry."""
    head = (
        "| result | T_f (s) | R (m) | test | masked μ | accuracy | ADE ego (m) | FDE ego (m) "
        "| ADE members (m) | FDE members (m) | samples | ms/sample | ms/batch | train (s) |"
    )
    lines = [head, "|" + "---|" * 14]
    for e in sorted(results, key=_order):
        lines.append(
            f"| {e['framework']} | {e['horizon_s']:g} | {e['radius_m']:g} | "
            f"{e.get('test_on', 'split')} | {_num(e.get('d_qtc_masked_mean'))} | "
            f"{_num(e.get('accuracy'))} | {_num(e.get('ade_ego'))} | {_num(e.get('fde_ego'))} | "
            f"{_num(e.get('ade_members'))} | {_num(e.get('fde_members'))} | "
            f"{e.get('samples', '–')} | {_num(e.get('latency_ms_per_sample'), 2)} | "
            f"{_num(e.get('latency_ms_per_batch'), 2)} | {_num(e.get('train_time_s'), 1)} |"
        )
    return "\n".join(lines) + "\n"


def write_report(
    out_dir: str | Path,
    results: Sequence[dict[str, Any]],
    *,
    title: str,
    paper_table: str = "",
    notes: Sequence[str] = (),
    plots: Sequence[str] = (),
    replays: Sequence[str] = (),
) -> Path:
    """Write ``report.md``: the main table, the detail table, notes, the plots and the
    replays (a ``.gif`` is shown, other files are linked)."""
    parts = [f"# {title}\n"]
    parts.append(
        "Normalised mean (μ) and standard deviation (σ) of the conceptual QTC distance d_QTC over "
        "labels, horizon steps and test samples (impossible symbols counted literally as 10, as in "
        "the paper; σ over every label position). Lower is better; the best of each column and "
        "horizon is in bold."
    )
    if paper_table:
        which = {"table1": "Table I", "table2": "Table II"}[paper_table]
        parts.append(
            f"Numbers in brackets are the paper's published values ({which}); its σ is of "
            "another quantity (smaller than any spread of whole-number distances at its μ can "
            "be: likely over per-batch means), so compare μ only."
        )
    parts.append("\n" + markdown_table(results, paper_table=paper_table))
    parts.append("## Details\n\n" + detail_table(results))
    if notes:
        parts.append("## Notes\n\n" + "\n".join(f"- {n}" for n in notes) + "\n")
    if plots:
        parts.append("## Plots\n\n" + "\n".join(f"![{Path(p).stem}]({p})" for p in plots) + "\n")
    if replays:
        lines = [
            "The test split's first minutes replayed through the online predictor "
            "(`masi replay`): one ego's radial cluster, its predicted and true QTC relations "
            "and the predicted paths.",
            "",
        ]
        for p in sorted(replays, key=lambda p: not p.endswith(".gif")):
            if p.endswith(".gif"):
                lines.append(f"![replay (preview)]({p})")
            else:
                lines.append("")
                lines.append(f"[{Path(p).name}]({p}): the player with a time slider (a browser)")
        parts.append("## Replay\n\n" + "\n".join(lines) + "\n")
    return write_text(Path(out_dir) / "report.md", "\n".join(parts))
