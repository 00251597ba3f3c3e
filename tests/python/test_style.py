"""Lint and format (docs/development.md, "Lint and format"): the project's sources pass
``ruff check``, ``ruff format --check`` and ``clang-format --dry-run -Werror``, run as
``bash scripts/format.sh --check`` runs them, and a failure names every offending file.

ruff and clang-format come with the test extra (``pip install -e '.[test]'``), as pytest
does: a missing tool is a failure that says how to install it.
"""

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
FORMAT_SH = ROOT / "scripts" / "format.sh"


def _tool(name: str):
    """The tool beside this interpreter (a virtual environment run without activating it),
    else the one on PATH, else None."""
    here = Path(sys.executable).parent / name
    return str(here) if here.is_file() else shutil.which(name)


@pytest.fixture(scope="module")
def tools() -> dict:
    found = {"RUFF": _tool("ruff"), "CLANG_FORMAT": _tool("clang-format")}
    missing = [name for name, path in zip(("ruff", "clang-format"), found.values()) if path is None]
    if missing:
        pytest.fail(f"{' and '.join(missing)} not installed (pip install -e '.[test]')")
    return found


def _format_sh(tools: dict, *args) -> subprocess.CompletedProcess:
    return subprocess.run(
        ["bash", str(FORMAT_SH), *map(str, args)],
        cwd=ROOT,
        env={**os.environ, **tools},
        capture_output=True,
        text=True,
        timeout=600,
    )


def _versions(tools: dict) -> str:
    return "; ".join(
        subprocess.run([path, "--version"], capture_output=True, text=True).stdout.strip()
        for path in tools.values()
    )


def test_the_sources_pass_ruff_and_clang_format(tools):
    r = _format_sh(tools, "--check")
    assert r.returncode == 0, (
        "the sources fail the lint or format checks; `bash scripts/format.sh` fixes the layout and "
        f"the import order, the rest needs a hand fix (tools: {_versions(tools)}):\n{r.stdout}{r.stderr}"
    )


# The files of the check below: what each one breaks.
_SAMPLES = {
    "clean.py": "import os\n\nprint(os.sep)\n",
    "unused_import.py": "import os\n\nprint(1)\n",  # F401
    "unsorted_imports.py": "import sys\nimport os\n\nprint(os.sep, sys.argv)\n",  # I001
    "unformatted.py": "x = {  'a':1 }\nprint(x)\n",  # layout
    "clean.cpp": "int f() { return 1; }\n",
    "unformatted.cpp": "int  f( ){return 1;}\n",  # layout
    "unformatted.hpp": "#pragma once\nint g( );\n",  # layout
}
_OFFENDING = sorted(set(_SAMPLES) - {"clean.py", "clean.cpp"})


def _write_samples(folder: Path) -> None:
    folder.mkdir()
    for name, text in _SAMPLES.items():
        (folder / name).write_text(text)


def test_the_check_names_each_offending_file_and_no_clean_one(tools, tmp_path):
    _write_samples(tmp_path / "src")
    r = _format_sh(tools, "--check", tmp_path / "src")
    out = r.stdout + r.stderr
    assert r.returncode == 1, out
    named = {name for name in _SAMPLES if f"src/{name}:" in out or f"src/{name}\n" in out}
    assert sorted(named) == _OFFENDING, out


def test_format_fixes_the_layout_and_import_order_and_leaves_the_rest_to_hand(tools, tmp_path):
    _write_samples(tmp_path / "src")
    assert _format_sh(tools, tmp_path / "src").returncode == 0
    assert (tmp_path / "src" / "unsorted_imports.py").read_text().startswith("import os\nimport sys\n")
    assert (tmp_path / "src" / "unformatted.py").read_text() == 'x = {"a": 1}\nprint(x)\n'
    assert (tmp_path / "src" / "unformatted.cpp").read_text() == "int f() { return 1; }\n"
    assert (tmp_path / "src" / "clean.py").read_text() == _SAMPLES["clean.py"]
    r = _format_sh(tools, "--check", tmp_path / "src")
    out = r.stdout + r.stderr
    # An unused import is a lint finding: the formatter keeps it and the check still names it.
    assert r.returncode == 1 and "unused_import.py:1:8: F401" in out, out
    assert "unformatted" not in out and "unsorted" not in out, out


def test_the_check_refuses_a_path_that_does_not_exist(tools, tmp_path):
    r = _format_sh(tools, "--check", tmp_path / "missing")
    assert r.returncode == 2 and "no such file or folder" in r.stderr
