"""The README keeps its promises: a two-line quick start that .ci/run follows, and a Python
example that runs as printed."""

from __future__ import annotations

import re
import subprocess
from pathlib import Path

import matplotlib

matplotlib.use("Agg")

ROOT = Path(__file__).parents[1]
README = (ROOT / "README.md").read_text()


def _block(after_heading: str, lang: str = "") -> str:
    section = README.split(after_heading, 1)[1]
    m = re.search(r"```" + lang + r"\n(.*?)```", section, re.S)
    assert m is not None
    return m.group(1)


def test_quick_start_is_two_commands_and_ci_runs_the_second() -> None:
    lines = [ln for ln in _block("## Quick start").splitlines() if ln.strip()]
    assert len(lines) == 2
    assert "cyltrack reproduce" in lines[0] and "pytest" in lines[1]
    assert all(ln.startswith("python3.11 -m venv ") for ln in lines)
    awk = subprocess.run(
        ["bash", "-c", "awk '/^## Quick start/{f=1; next} f && /^```/{n++; next} f && n==1 "
                       "{print}' README.md | sed -n 2p"], cwd=ROOT, capture_output=True,
        text=True, check=True)
    assert awk.stdout.strip() == lines[1]
    assert "README.md" in (ROOT / ".ci" / "run").read_text()


def test_the_python_example_runs() -> None:
    code = _block("## Python", "python")
    namespace: dict[str, object] = {}
    exec(compile(code, "README.md", "exec"), namespace)  # noqa: S102 - our own README
    # 15 columns, and the limit events' limit_time, limit_depth, limit_fraction
    assert namespace["batch"].to_frame().shape == (3000, 18)  # type: ignore[attr-defined]
