"""No function in src/ or benchmarks/ is longer than 60 lines (from its ``def`` line to its last line,
nested functions counted in their own and in the enclosing one): a function a reader can hold in one screen.

``python tests/test_function_length.py`` lists the functions over the limit.
"""

from __future__ import annotations

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
MAX_LINES = 60
TEMPORARY_EXCEPTIONS: set[str] = set()  # none: a file listed here is skipped until its functions are split


def long_functions(root: Path = ROOT, max_lines: int = MAX_LINES) -> list[tuple[str, int, str, int]]:
    """(path relative to ``root``, line, qualified name, length in lines) of every function in src/ and
    benchmarks/ longer than ``max_lines``."""
    found = []
    for path in sorted([*(root / "src").rglob("*.py"), *(root / "benchmarks").rglob("*.py")]):
        rel = path.relative_to(root).as_posix()
        found += [(rel, *f) for f in _long_in(ast.parse(path.read_text(), rel), max_lines)]
    return found


def _long_in(tree: ast.AST, max_lines: int, prefix: str = "") -> list[tuple[int, str, int]]:
    out = []
    for node in ast.iter_child_nodes(tree):
        if not isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)):
            out += _long_in(node, max_lines, prefix)
            continue
        name = prefix + node.name
        length = node.end_lineno - node.lineno + 1
        if not isinstance(node, ast.ClassDef) and length > max_lines:
            out.append((node.lineno, name, length))
        out += _long_in(node, max_lines, name + ".")
    return out


def test_no_function_is_over_60_lines():
    found = [f for f in long_functions() if f[0] not in TEMPORARY_EXCEPTIONS]
    assert not found, "functions over 60 lines (split them):\n" + "\n".join(
        f"  {path}:{line} {name} ({length} lines)" for path, line, name, length in found)


def test_the_checker_finds_a_long_function_and_measures_from_def_to_last_line():
    body = "\n".join(f"    x{i} = {i}" for i in range(MAX_LINES - 1))
    src = f"class C:\n    def short(self):\n        pass\n\n    def long(self):\n{body.replace('    ', '        ')}\n"
    assert _long_in(ast.parse(src), MAX_LINES) == []  # def line + 59 lines: exactly 60
    assert _long_in(ast.parse(src + "        y = 0\n"), MAX_LINES) == [(5, "C.long", 61)]


if __name__ == "__main__":
    for path, line, name, length in long_functions():
        print(f"{path}:{line} {name} ({length} lines)")
