"""The layout's rules: which room may import which, what works without torch, and the CLI's
choices taken from the vocabularies rather than written out again."""

from __future__ import annotations

import ast
import re
import subprocess
import sys
from pathlib import Path

import pytest

import masi_fast
from masi_model.cli import build_parser
from masi_model.frameworks import PREDICTORS

ROOT = Path(__file__).resolve().parents[1]
PKG = ROOT / "python" / "masi_model"

#: Rooms below the batch pipeline: none of them may import it (the stream and the windows a
#: model reads are used online, without a run of the pipeline).
BELOW_PIPELINE = ("model", "training", "evaluation", "windows", "stream", "config")


def _imports(path: Path) -> set[str]:
    """Absolute names of the masi_model modules a file imports (relative imports resolved)."""
    parts = list(path.relative_to(PKG.parent).with_suffix("").parts)
    package = parts[:-1]  # a module's package; for __init__.py, the package itself
    found = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom):
            if node.level:
                base = package[: len(package) - node.level + 1]
                mod = ".".join(base + ([node.module] if node.module else []))
            else:
                mod = node.module or ""
            found.add(mod)
            found.update(f"{mod}.{a.name}" for a in node.names)
        elif isinstance(node, ast.Import):
            found.update(a.name for a in node.names)
    return {m for m in found if m.startswith("masi_model")}


@pytest.mark.parametrize("room", BELOW_PIPELINE)
def test_rooms_below_the_pipeline_never_import_it(room):
    files = sorted((PKG / room).rglob("*.py"))
    assert files, room
    for path in files:
        bad = {m for m in _imports(path) if m.startswith("masi_model.pipeline")}
        assert not bad, (path.relative_to(ROOT), bad)


def test_the_model_imports_neither_training_nor_evaluation():
    for path in sorted((PKG / "model").rglob("*.py")):
        bad = {
            m
            for m in _imports(path)
            if m.startswith(("masi_model.training", "masi_model.evaluation"))
        }
        assert not bad, (path.relative_to(ROOT), bad)


def test_no_grab_bag_modules_and_one_meaning_per_name():
    names = {p.stem for p in PKG.rglob("*.py")}
    assert not names & {"utils", "tools", "checks", "files", "misc", "helpers"}
    assert not (PKG / "data").exists(), "package data lives beside the module that reads it"


def test_base_install_encodes_a_scene_without_torch(tmp_path):
    """``masi encode`` and the run config need numpy and masi_fast only: torch made
    unimportable, the command still writes its output (and the config still loads)."""
    scene = ROOT / "tests" / "data" / "ethucy" / "biwi_eth_excerpt.txt"
    out = tmp_path / "q.npz"
    code = (
        "import sys; sys.modules['torch'] = None\n"
        "from masi_model import config\n"
        "assert config.resolve().train.epochs == 0\n"
        "from masi_model.cli import main\n"
        f"sys.exit(main(['encode', {str(scene)!r}, {str(out)!r}]))\n"
    )
    run = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert run.returncode == 0, run.stderr
    assert out.is_file() and "torch" not in run.stderr
    # The rooms that need torch say how to install it.
    code = "import sys; sys.modules['torch'] = None\nimport masi_model.stream\n"
    run = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert run.returncode != 0 and "pip install 'masi[model]'" in run.stderr


def _choices(parser, command: str, option: str) -> tuple:
    sub = next(a for a in parser._actions if a.dest == "command")
    action = next(a for a in sub.choices[command]._actions if option in a.option_strings)
    return tuple(action.choices)


def test_cli_choices_come_from_the_vocabularies():
    parser = build_parser()
    # --framework takes the predictors' vocabulary and its aliases (frameworks.predictor_name)
    for name, want in [(p, p) for p in PREDICTORS] + [("qtc4", "QTC-4"), ("CV", "cv")]:
        args = parser.parse_args(["stream", "--model", "m", "--framework", name])
        assert args.framework == want
    assert _choices(parser, "encode", "--variant") == masi_fast.VARIANTS
    assert _choices(parser, "encode", "--definition") == masi_fast.DEFINITIONS


def test_demo_help_states_the_readme_times():
    """The demo's help and the README's quickstart give the same wall times."""
    readme = (ROOT / "README.md").read_text(encoding="utf-8")
    quick = re.search(
        r"about (\S+) minutes on 2 quiet CPU cores, `--quick` about (\d+) seconds", readme
    )
    assert quick, "README quickstart states the demo's times"
    sub = next(a for a in build_parser()._actions if a.dest == "command")
    text = " ".join(sub.choices["demo"].description.split())
    want = f"About {quick[1]} minutes on 2 quiet CPU cores; --quick about {quick[2]} seconds"
    assert want in text


def _layout_block() -> str:
    readme = (ROOT / "README.md").read_text(encoding="utf-8")
    section = readme.split("\n## Layout\n", 1)[1].split("\n## ", 1)[0]
    return section.split("```", 2)[1]


def test_readme_layout_names_every_module():
    """README's layout is drawn from the tree: every Python module and Rust file is named."""
    block = _layout_block()
    words = set(re.findall(r"[A-Za-z_][A-Za-z0-9_]*", block))
    missing = []
    for base in (PKG, ROOT / "python" / "masi_fast"):
        for path in base.rglob("*.py"):
            if path.name != "__init__.py" and path.stem.lstrip("_") not in words:
                missing.append(str(path.relative_to(ROOT)))
    for path in (ROOT / "rust" / "src").rglob("*.rs"):
        if path.stem not in ("lib", "mod") and path.stem not in words:
            missing.append(str(path.relative_to(ROOT)))
    assert not missing, f"README layout leaves out: {missing}"
