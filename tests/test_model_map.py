"""docs/model.md stays true: every row names a file that exists and a function defined there.

Pure Python (reads files only): needs neither the compiled engine nor any dependency.
"""

from __future__ import annotations

import pathlib
import re

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[1]
MODEL = ROOT / "docs" / "model.md"
#: a table row ``| equation | what | `path::function` |``.
ROW = re.compile(r"^\|\s*(?P<eq>[^|]+?)\s*\|[^|]*\|\s*`(?P<path>[^`:]+)::(?P<name>\w+)`\s*\|\s*$")


def _rows() -> list[tuple[str, str, str]]:
    return [
        (m["eq"], m["path"], m["name"])
        for line in MODEL.read_text(encoding="utf-8").splitlines()
        if (m := ROW.match(line))
    ]


def _defines(path: pathlib.Path, name: str) -> bool:
    text = path.read_text(encoding="utf-8")
    if path.suffix == ".rs":
        pattern = rf"\bfn\s+{name}\b"
    elif path.suffix == ".py":
        pattern = rf"^\s*(?:async\s+)?def\s+{name}\b"
    else:
        raise AssertionError(f"{path}: only .rs and .py files can be mapped")
    return re.search(pattern, text, flags=re.MULTILINE) is not None


def test_the_map_covers_at_least_ten_equations():
    equations = {eq for eq, _, _ in _rows() if eq.startswith("Eq.")}
    assert len(equations) >= 10, sorted(equations)


def test_every_table_row_is_read():
    # a row of a table that the pattern misses would escape the checks below.
    lines = MODEL.read_text(encoding="utf-8").splitlines()
    body = [
        line
        for line in lines
        if line.startswith("|") and "::" in line and not line.startswith("| ---")
    ]
    assert len(body) == len(_rows())


@pytest.mark.parametrize(("equation", "path", "name"), _rows())
def test_the_function_exists_where_the_map_says(equation, path, name):
    file = ROOT / path
    assert file.is_file(), f"{equation}: {path} does not exist"
    assert _defines(file, name), f"{equation}: {path} does not define {name}"
