"""The documentation: the Sphinx site builds without a warning, tutorials executed; and no file
that ships cites the team's notes, which do not."""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs"
TUTORIALS = ("first_run", "own_controller", "sweep_tune_benchmark", "printing", "hardware_loop",
             "rl_policy")
# the names of the notes, spelled so that this file does not match itself
NOTES = re.compile(r"PAPER" r"_NOTES|\bDESIGN\b")
SHIPPED = ("src", "tests", "benchmarks", "examples", "docs", ".ci")
TEXT = {".py", ".md", ".toml", ".txt", ".rst", ".cfg", ".ini", ".json", ".yml", ".yaml",
        ".gcode", ".urdf", ".html", ".j2", ""}


def test_docs_build_without_a_warning_with_the_tutorials_executed(tmp_path: Path) -> None:
    """``python -m sphinx -W -b html docs OUT`` (every warning an error, every tutorial run by
    its kernel), then each tutorial's page holds its executed outputs and a figure where it
    draws one, and the API reference its classes."""
    pytest.importorskip("sphinx", reason="the docs extra (in the test extra) builds the docs")
    pytest.importorskip("myst_nb", reason="the docs extra (in the test extra) builds the docs")
    out = tmp_path / "html"
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(
        [str(ROOT / "src"), *filter(None, os.environ.get("PYTHONPATH", "").split(os.pathsep))])}
    env.pop("CYLTRACK_DOCS_EXECUTE", None)  # the real build: tutorials executed
    proc = subprocess.run([sys.executable, "-m", "sphinx", "-W", "--keep-going", "-q", "-b",
                           "html", "-d", str(tmp_path / "doctrees"), str(DOCS), str(out)],
                          cwd=ROOT, env=env, capture_output=True, text=True, timeout=900)
    assert proc.returncode == 0, proc.stdout[-4000:] + proc.stderr[-8000:]
    # Sphinx's own messages: not ipykernel's notice about its local TCP transport, nor what a
    # kernel's event loop logs while it shuts down (a tornado/asyncio record and its traceback,
    # e.g. "Socket operation on non-socket" from a ZMQ stream closed under it, seen once on a
    # loaded machine): -W already fails the build on any Sphinx warning
    messages = [line for line in proc.stderr.splitlines() if not line.startswith("[IPKernelApp]")]
    kernel = re.compile(r"^(?:(?:ERROR|WARNING):(?:tornado|asyncio)\b|\s|Traceback |zmq\.error\.)")
    assert not [m for m in messages if ("WARNING" in m or "ERROR" in m) and not kernel.match(m)
                ], "\n".join(messages)
    for name in TUTORIALS:
        page = (out / "tutorials" / f"{name}.html").read_text(encoding="utf-8")
        assert "cell_output" in page, f"{name}: no executed output"
        assert "Traceback" not in page, f"{name}: a cell raised"
    for name in ("first_run", "printing", "hardware_loop"):
        page = (out / "tutorials" / f"{name}.html").read_text(encoding="utf-8")
        assert re.search(r'<img[^>]+src="[^"]*\.png"', page), f"{name}: no figure"
    api = (out / "api.html").read_text(encoding="utf-8")
    for obj in ("cyltrack.sim.result.Result", "cyltrack.control.abi.compile_law",
                "cyltrack.runtime.Runtime", "cyltrack.gym.evaluate"):
        assert f'id="{obj}"' in api, f"the API reference lacks {obj}"
    for page in ("paper/audit", "paper/corrections", "paper/choices", "concepts", "cluster",
                 "installation", "cache"):
        assert (out / f"{page}.html").is_file(), page


def _shipped_files() -> list[Path]:
    files = [ROOT / "README.md", ROOT / "CONTRIBUTING.md", ROOT / "pyproject.toml"]
    for top in SHIPPED:
        for path in sorted((ROOT / top).rglob("*")):
            parts = set(path.relative_to(ROOT).parts)
            if (path.is_file() and path.suffix in TEXT and "_build" not in parts
                    and "__pycache__" not in parts and ".jupyter_cache" not in parts):
                files.append(path)
    return files


def test_no_shipped_file_cites_the_notes_that_do_not_ship() -> None:
    """Citations point at the docs pages; the team's notes are not part of a clone."""
    found = []
    for path in _shipped_files():
        for n, line in enumerate(path.read_text(encoding="utf-8", errors="replace")
                                 .splitlines(), 1):
            if NOTES.search(line):
                found.append(f"{path.relative_to(ROOT)}:{n}: {line.strip()}")
    assert len(_shipped_files()) > 100  # the walk saw the tree
    assert not found, "\n".join(found)


def test_the_citation_check_finds_a_citation() -> None:
    """The pattern catches both ways the notes were cited, and not the words around them."""
    assert NOTES.search("the closed forms (" + "PAPER" + "_NOTES §2)")
    assert NOTES.search('(' + "DES" "IGN" + ', "The kernel ABI")')
    assert not NOTES.search("the design chosen here; DESIGNER; designs")
