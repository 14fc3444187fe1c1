"""The size rule of python/: no file over MAX_LINES lines, no function over MAX_FUNC lines.

    python .ci/check_sizes.py [ROOT]      # ROOT: default python/ of this checkout

Prints every file and function over its limit (a function from its ``def`` line, decorators
left out, to its last line) and exits 1 when there is one.
"""

from __future__ import annotations

import ast
import sys
from pathlib import Path

MAX_LINES = 450
MAX_FUNC = 80


def main(root: Path) -> int:
    root = root.resolve()
    files = sorted(root.rglob("*.py"))
    bad = []
    longest_file, longest_func = (0, ""), (0, "")
    for full in files:
        text = full.read_text("utf-8")
        path = full.relative_to(root.parent)
        n = len(text.splitlines())
        longest_file = max(longest_file, (n, str(path)))
        if n > MAX_LINES:
            bad.append(f"{path}: {n} lines (> {MAX_LINES})")
        for node in ast.walk(ast.parse(text, str(path))):
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                size = node.end_lineno - node.lineno + 1
                where = f"{path}:{node.lineno} {node.name}"
                longest_func = max(longest_func, (size, where))
                if size > MAX_FUNC:
                    bad.append(f"{where}: {size} lines (> {MAX_FUNC})")
    print(f"{len(files)} files; longest file {longest_file[1]} ({longest_file[0]} lines)")
    print(f"longest function {longest_func[1]} ({longest_func[0]} lines)")
    for line in bad:
        print("TOO LONG", line)
    print("ok" if not bad else f"{len(bad)} over the limits")
    return 1 if bad else 0


if __name__ == "__main__":
    default = Path(__file__).resolve().parent.parent / "python"
    sys.exit(main(Path(sys.argv[1]) if len(sys.argv) > 1 else default))
