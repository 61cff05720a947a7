"""The documentation stays true: its examples run, its option lists match the command line.

* ``README.md``: every command of its ``sh`` blocks that starts with ``meshmap`` runs in-process
  (``meshmap.cli.main.main``), in README order, in a temporary directory holding a copy of
  ``data/``, and exits with 0; its Python blocks run there too (``exec``), in the same order.
  Lines that install (``pip``) and other programs are skipped. The test command stays where
  ``.ci/run`` reads it.
* ``docs/cli.md``: every ``meshmap`` example of its ``sh`` blocks parses (not run: some take
  seconds), and every option of every command is mentioned.
* Links between the Markdown files point to files and headings that exist.
* No text file of the project mentions material outside the repository or talks about how
  the work was organised.
"""

from __future__ import annotations

import contextlib
import io
import os
import re
import shlex
import shutil
import subprocess
import warnings
from pathlib import Path

import pytest

from meshmap.cli.main import build_parser, main

ROOT = Path(__file__).resolve().parent.parent
README = ROOT / "README.md"
CLI_DOC = ROOT / "docs" / "cli.md"
TEST_COMMAND = ("python3 -m pip install '.[test]' && python3 -m pip install --no-deps Printrun"
                " && pytest -n auto")

_FENCE = re.compile(r"^```(\w*)[^\n]*\n(.*?)^```[ \t]*$", re.MULTILINE | re.DOTALL)


def blocks(path: Path) -> list[tuple[str, str]]:
    """``(language, text)`` of every fenced block of a Markdown file, in order."""
    return [(m.group(1), m.group(2)) for m in _FENCE.finditer(path.read_text(encoding="utf-8"))]


def shell_lines(text: str) -> list[str]:
    """The logical lines of a shell block: ``\\``-continued lines joined."""
    out, current = [], ""
    for line in text.splitlines():
        stripped = line.rstrip()
        if stripped.endswith("\\"):
            current += stripped[:-1] + " "
            continue
        out.append((current + stripped).strip())
        current = ""
    if current.strip():
        out.append(current.strip())
    return [line for line in out if line]


def meshmap_commands(path: Path) -> list[list[str]]:
    """The arguments of every ``meshmap ...`` line of the ``sh`` blocks, comments removed."""
    out = []
    for lang, text in blocks(path):
        if lang != "sh":
            continue
        for line in shell_lines(text):
            words = shlex.split(line, comments=True)
            if words and words[0] == "meshmap" and "pip" not in words:
                out.append(words[1:])
    return out


@pytest.fixture
def workdir(tmp_path, monkeypatch):
    """A temporary directory holding a copy of the repository's ``data/``, made current."""
    shutil.copytree(ROOT / "data", tmp_path / "data")
    monkeypatch.chdir(tmp_path)
    return tmp_path


def _run(args: list[str]) -> tuple[int, str]:
    """``meshmap ARGS`` in-process: its exit code and what it printed on stderr."""
    err = io.StringIO()
    with warnings.catch_warnings(), contextlib.redirect_stdout(io.StringIO()), \
            contextlib.redirect_stderr(err):
        try:
            code = main(args)
        except SystemExit as exc:  # argparse refusing the command line
            code = exc.code if isinstance(exc.code, int) else 1
    return code, err.getvalue()


# --- README ------------------------------------------------------------------------------
def test_readme_keeps_the_test_command_where_ci_reads_it():
    lines = README.read_text(encoding="utf-8").splitlines()
    at = lines.index("<!-- test-command -->")
    assert lines[at + 1] == "```sh"
    assert lines[at + 2] == TEST_COMMAND


def test_readme_is_short():
    assert len(README.read_text(encoding="utf-8").splitlines()) < 200


def test_readme_examples_run(workdir):
    """Every shell example and Python block of the README, in order, from a copy of data/."""
    ran = 0
    for lang, text in blocks(README):
        if lang == "sh":
            for line in shell_lines(text):
                words = shlex.split(line, comments=True)
                if not words or words[0] != "meshmap" or "pip" in words:
                    continue
                code, err = _run(words[1:])
                assert code == 0, f"{line!r} exited with {code}:\n{err}"
                ran += 1
        elif lang == "python":
            with warnings.catch_warnings(), contextlib.redirect_stdout(io.StringIO()):
                exec(compile(text, "README.md", "exec"), {"__name__": "readme"})  # noqa: S102
            ran += 1
    assert ran >= 5


def test_readme_picture_exists_and_is_small():
    text = README.read_text(encoding="utf-8")
    images = re.findall(r"!\[[^\]]*\]\(([^)]+)\)", text)
    assert images
    for image in images:
        path = ROOT / image
        assert path.is_file(), image
        # a three-panel picture as meshmap writes it (about 280 kB); the checkout stays small
        assert path.stat().st_size < 400_000, image


# --- docs/cli.md -------------------------------------------------------------------------
def _subparsers() -> dict:
    parser = build_parser()
    for action in parser._actions:
        if action.choices and isinstance(action.choices, dict):
            return action.choices
    raise AssertionError("no subcommands")


def test_cli_examples_parse():
    commands = meshmap_commands(CLI_DOC)
    assert len(commands) >= len(_subparsers())
    parser = build_parser()
    for args in commands:
        try:
            parser.parse_args(args)
        except SystemExit as exc:
            raise AssertionError(f"meshmap {shlex.join(args)} does not parse") from exc


def test_cli_doc_has_every_command_and_option():
    text = CLI_DOC.read_text(encoding="utf-8")
    missing = []
    for name, sub in _subparsers().items():
        if not re.search(rf"`meshmap {name}\b", text):
            missing.append(f"meshmap {name}")
        for action in sub._actions:
            for option in action.option_strings:
                if not re.search(rf"(?<![\w-]){re.escape(option)}(?![\w-])", text):
                    missing.append(f"meshmap {name} {option}")
    assert not missing, f"docs/cli.md does not mention: {', '.join(missing)}"


# --- links -------------------------------------------------------------------------------
def _anchor(heading: str) -> str:
    """GitHub's anchor of a heading: lower case, punctuation dropped, spaces to hyphens."""
    return re.sub(r"[^\w\- ]", "", heading.strip().lower()).replace(" ", "-")


def _anchors(path: Path) -> set[str]:
    text = _FENCE.sub("", path.read_text(encoding="utf-8"))
    return {_anchor(h) for h in re.findall(r"^#+ (.+)$", text, re.MULTILINE)}


MARKDOWN = [README, ROOT / "CHANGELOG.md", ROOT / "data" / "README.md",
            *sorted((ROOT / "docs").glob("*.md"))]


@pytest.mark.parametrize("path", MARKDOWN, ids=lambda p: str(p.relative_to(ROOT)))
def test_markdown_links_resolve(path):
    text = _FENCE.sub("", path.read_text(encoding="utf-8"))
    for target in re.findall(r"\]\(([^)\s]+)\)", text):
        if re.match(r"[a-z]+:", target):  # a web address
            continue
        file, _, anchor = target.partition("#")
        dest = (path.parent / file).resolve() if file else path
        assert dest.exists(), f"{path.relative_to(ROOT)}: {target} does not exist"
        if anchor and dest.suffix == ".md":
            assert anchor in _anchors(dest), f"{path.relative_to(ROOT)}: no heading for {target}"


#: The pages whose tables are checked.
TABLES = [README, ROOT / "CHANGELOG.md", CLI_DOC, ROOT / "docs" / "maths.md",
          ROOT / "docs" / "benchmarks.md", ROOT / "docs" / "dependencies.md"]


@pytest.mark.parametrize("path", TABLES, ids=lambda p: str(p.relative_to(ROOT)))
def test_markdown_tables_have_one_cell_per_column(path):
    """Every row of a table has the header's cells (a bare | in a cell, as in ||K||, splits it:
    it must be written \\|)."""
    lines = _FENCE.sub("", path.read_text(encoding="utf-8")).splitlines()
    cells = [len(re.split(r"(?<!\\)\|", line)) if line.startswith("|") else 0 for line in lines]
    for i, n in enumerate(cells):
        if n and i and cells[i - 1]:
            assert n == cells[i - 1], f"{path.relative_to(ROOT)}: {lines[i][:80]}"


# --- what the project talks about ---------------------------------------------------------
#: Material outside the repository, and talk about how the work was organised (written so
#: that this file does not match them itself).
FORBIDDEN = [r"MATH-NOTE[S]", r"\.\./share[d]", r"the brie[f]", r"the issu[e]",
             r"issu[e] #?[0-9]+", r"this sessio[n]", r"this sto[p]", r"last sto[p]",
             r"foundation issu[e]", r"steerin[g]"]
_TEXT_DIRS = ("meshmap", "fitting", "cli", "tests", "benchmarks", "data", "docs", ".ci")


def _project_files() -> list[Path]:
    """The tracked files (``git ls-files``), or the project's folders outside a checkout."""
    try:
        listed = subprocess.run(["git", "ls-files", "-z"], cwd=ROOT, capture_output=True,
                                check=True).stdout.decode().split("\0")
        return [ROOT / name for name in listed if name]
    except (OSError, subprocess.CalledProcessError):
        found = [p for p in ROOT.iterdir() if p.is_file()]
        for folder in _TEXT_DIRS:
            for base, dirs, files in os.walk(ROOT / folder):
                dirs[:] = [d for d in dirs if not d.startswith((".", "__"))]
                found += [Path(base) / f for f in files]
        return found


def test_no_file_mentions_outside_material_or_process():
    pattern = re.compile("|".join(FORBIDDEN), re.IGNORECASE)
    hits = []
    for path in _project_files():
        try:
            data = path.read_bytes()
        except OSError:  # listed but not in the working tree
            continue
        if b"\0" in data:
            continue
        try:
            text = data.decode("utf-8")
        except UnicodeDecodeError:
            continue
        for number, line in enumerate(text.splitlines(), 1):
            if pattern.search(line):
                hits.append(f"{path.relative_to(ROOT)}:{number}: {line.strip()}")
    assert not hits, "\n".join(hits)
