"""The README and the documentation site: every command they show runs (on a reduced setting),
the site builds with ``mkdocs build --strict``, the README stays short.

A fenced ``bash`` or ``python`` block is marked on the line before it (docs/contributing.md):
``<!-- test -->``, ``<!-- test {"as written": "as run", ...} -->`` (substitutions that shorten
it) or ``<!-- no-test: why -->``. The marked blocks of a page run in order in one fresh folder.
"""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
import sysconfig
from dataclasses import dataclass
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PAGES = [ROOT / "README.md", *sorted((ROOT / "docs").rglob("*.md"))]
COMMAND_LANGUAGES = ("bash", "sh", "shell", "console", "python", "py")
_FENCE = re.compile(r"^(\s*)(`{3,})(\S*)[^\n]*$")
_MARKER = re.compile(r"^\s*<!--\s*(test|no-test)\b(.*?)-->\s*$")
#: Defined for the bash blocks: a venv with this package installed from the repository's wheel,
#: its dependencies linked from the test environment after the install (what ``pip install .``
#: gives, without downloading them again). The wheel is built once per session
#: (:func:`package_wheel`) and installed by the test environment's pip (``pip --python``), so a
#: page neither builds the package again nor waits for ``ensurepip``.
_PREAMBLE = r"""
set -euo pipefail
rc_test_venv() {
  python3 -m venv --without-pip "$1"
  "$RC_TEST_PYTHON" -m pip --python "$1/bin/python" install --quiet --no-deps "$RC_WHEEL"
  "$1/bin/python" - "$RC_TEST_SITE" <<'PY'
import site, sys
with open(site.getsitepackages()[0] + "/rc_test_deps.pth", "w") as pth:
    pth.write(f"import site; site.addsitedir({sys.argv[1]!r})\n")
PY
}
"""


@dataclass
class Block:
    page: Path
    line: int
    language: str
    code: str
    marker: str | None  # "test", "no-test" or None
    argument: str  # the substitutions (JSON) or the reason

    @property
    def where(self) -> str:
        return f"{self.page.relative_to(ROOT)}:{self.line}"

    def substitutions(self) -> dict[str, str]:
        return json.loads(self.argument) if self.argument.strip() else {}

    def as_run(self) -> str:
        code = self.code
        for old, new in self.substitutions().items():
            code = code.replace(old, new)
        return code


def blocks(page: Path) -> list[Block]:
    """The command blocks of a page, with the marker on the line before each."""
    lines = page.read_text(encoding="utf-8").splitlines()
    out, i = [], 0
    while i < len(lines):
        fence = _FENCE.match(lines[i])
        if not fence:
            i += 1
            continue
        indent, ticks, language = fence.groups()
        end = next((j for j in range(i + 1, len(lines)) if lines[j].strip() == ticks), len(lines))
        if language in COMMAND_LANGUAGES:
            code = "\n".join(line[len(indent) :] for line in lines[i + 1 : end]) + "\n"
            marker = _MARKER.match(lines[i - 1]) if i > 0 else None
            kind, argument = (marker.group(1), marker.group(2)) if marker else (None, "")
            out.append(Block(page, i + 1, language, code, kind, argument.strip()))
        i = end + 1
    return out


ALL_BLOCKS = [b for page in PAGES for b in blocks(page)]


def test_the_block_reader_sees_markers_and_substitutions(tmp_path):
    page = tmp_path / "p.md"
    page.write_text(
        'text\n<!-- test {"--trials 100": "--trials 1"} -->\n```bash\nrc run --trials 100\n```\n'
        "```python\nprint(1)\n```\n<!-- no-test: a server -->\n```bash\nrc view --open\n```\n"
        "```yaml\nkey: 1\n```\n"
    )
    found = blocks(page)
    assert [(b.language, b.marker) for b in found] == [
        ("bash", "test"),
        ("python", None),
        ("bash", "no-test"),
    ]
    assert found[0].as_run() == "rc run --trials 1\n"
    assert found[2].argument == ": a server"


def test_readme_is_at_most_300_lines():
    assert len((ROOT / "README.md").read_text().splitlines()) <= 300


@pytest.mark.parametrize("block", ALL_BLOCKS, ids=[b.where for b in ALL_BLOCKS])
def test_every_command_block_is_marked(block):
    """A command shown in the docs runs in the tests, or says why it cannot; a substitution
    that no longer matches the block (the command changed) is an error too."""
    assert block.marker is not None, (
        f"{block.where}: mark this {block.language} block for tests/test_docs.py on the line "
        'before it: <!-- test -->, <!-- test {"as written": "as run"} --> or '
        "<!-- no-test: reason --> (docs/contributing.md)"
    )
    if block.marker == "no-test":
        assert re.match(r":\s*\S", block.argument), f"{block.where}: no-test needs ': reason'"
        return
    for old in block.substitutions():
        assert old in block.code, f"{block.where}: substitution {old!r} matches nothing"


@pytest.fixture(scope="session")
def package_wheel(session_dir) -> Path:
    """The package's wheel (``pip wheel --no-deps .``), built once per test session: the first
    ``pytest -n`` worker to ask builds it in ``session_dir`` under a file lock, the others read
    it."""
    from filelock import FileLock

    folder = session_dir / "package_wheel"
    with FileLock(str(session_dir / "package_wheel.lock")):
        if not list(folder.glob("*.whl")):
            build = [sys.executable, "-m", "pip", "wheel", "--quiet", "--no-deps", str(ROOT)]
            run = subprocess.run(
                [*build, "-w", str(folder)], capture_output=True, text=True, timeout=900
            )
            assert run.returncode == 0, run.stderr[-4000:]
        (wheel,) = folder.glob("*.whl")
        return wheel


def _run_page(page: Path, tmp_path: Path, wheel: Path | None = None) -> None:
    for name in ("benchmarks", "examples"):
        (tmp_path / name).symlink_to(ROOT / name)
    env = {
        **os.environ,
        "PATH": f"{Path(sys.executable).parent}{os.pathsep}{os.environ.get('PATH', '')}",
        "RC_REPO": str(ROOT),
        "RC_WHEEL": str(wheel or ""),
        "RC_TEST_PYTHON": sys.executable,
        "RC_TEST_SITE": sysconfig.get_paths()["purelib"],
        "MPLBACKEND": "Agg",
    }
    for i, block in enumerate(b for b in blocks(page) if b.marker == "test"):
        code = block.as_run()
        if block.language in ("python", "py"):
            script = tmp_path / f"block_{i}.py"
            script.write_text(code)
            argv = [sys.executable, str(script)]
        else:
            argv = ["bash", "-c", _PREAMBLE + code]
        run = subprocess.run(
            argv, cwd=tmp_path, env=env, capture_output=True, text=True, timeout=1800
        )
        assert run.returncode == 0, (
            f"{block.where} failed (exit {run.returncode}) as run:\n{code}\n"
            f"--- stdout\n{run.stdout[-4000:]}\n--- stderr\n{run.stderr[-4000:]}"
        )


RUN_PAGES = [p for p in PAGES if any(b.marker == "test" for b in blocks(p))]


def page_cost(page: Path) -> int:
    """A rough cost of running a page, the order in which the pages start (conftest.py): its
    command lines, a benchmark counted 3 and a campaign 2 (what they take against a plain
    command, roughly)."""
    lines = [ln for b in blocks(page) if b.marker == "test" for ln in b.as_run().splitlines()]

    def weight(line: str) -> int:
        if "benchmarks/" in line:
            return 3
        return 2 if " campaign " in line or " reproduce " in line else 1

    return sum(weight(line) for line in lines if line.strip())


@pytest.mark.slow
@pytest.mark.parametrize("page", RUN_PAGES, ids=[str(p.relative_to(ROOT)) for p in RUN_PAGES])
def test_page_commands_run(page, tmp_path, request):
    makes_venv = any("rc_test_venv" in b.as_run() for b in blocks(page) if b.marker == "test")
    _run_page(page, tmp_path, request.getfixturevalue("package_wheel") if makes_venv else None)


@pytest.mark.slow
def test_mkdocs_build_strict(tmp_path):
    """The site builds without a warning: links, the API reference from the docstrings, the
    CLI reference from the parser."""
    run = subprocess.run(
        [sys.executable, "-m", "mkdocs", "build", "--strict", "-d", str(tmp_path / "site")],
        cwd=ROOT,
        env={**os.environ, "NO_MKDOCS_2_WARNING": "1"},
        capture_output=True,
        text=True,
        timeout=900,
    )
    assert run.returncode == 0, run.stderr[-6000:]
    api = (tmp_path / "site" / "api" / "index.html").read_text()
    for name in ("api.plan", "api.simulate", "api.check", "api.run_campaign", "api.report"):
        assert f'id="robust_centroidal.{name}"' in api
    assert 'id="robust_centroidal.plans.motion.MotionPlan"' in api
    cli = (tmp_path / "site" / "cli" / "index.html").read_text()
    for command in ("plan", "simulate", "campaign", "report", "reproduce", "check", "view"):
        assert f"robust-centroidal {command}" in cli
    assert "cli-reference" not in cli
