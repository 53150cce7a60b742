"""The README and the manual run as written: every command and snippet, on small inputs.

Each page's fenced blocks run in order in a fresh copy of the folder that
``docs/example_inputs.py`` fills (the file names the examples use): ``sh`` blocks line by line
(a plain ``surfopt ...`` line in this process through click's runner, anything with shell syntax
through bash), ``console`` blocks as ``$ command`` followed by the output it must print, and
``python`` blocks by ``exec``. A block that cannot run here (``make test`` itself, a Dask
cluster, a minutes-long benchmark) is marked ``<!-- not run: why -->`` on the line before it;
those must stay few, and every ``surfopt`` command in them must still name a real subcommand
and real options. User documentation must not cite the tracker.
"""

from __future__ import annotations

import os
import re
import shlex
import shutil
import subprocess
import sys
import traceback
from dataclasses import dataclass
from pathlib import Path

import click
import pytest
from click.testing import CliRunner

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs"
PAGES = [ROOT / "README.md", DOCS / "index.md", *sorted((DOCS / "manual").glob("*.md"))]
RUN_LANGS = {"sh", "console", "python"}
#: Fence languages that hold no command to run (listings, file contents, directives).
INERT_LANGS = {"text", "json", "{toctree}", "{eval-rst}"}
MAX_NOT_RUN = 12
NOT_RUN = re.compile(r"^<!-- not run: (.+) -->$")
SHELL_SYNTAX = re.compile(r"[$|&;<>`()]|^\w+=")

sys.path.insert(0, str(DOCS))


@dataclass
class Block:
    page: Path
    line: int
    lang: str
    body: str
    not_run: str | None

    def __str__(self):
        return f"{self.page.relative_to(ROOT)}:{self.line}"


def blocks(page: Path) -> list[Block]:
    """The fenced blocks of a markdown page, with the ``not run`` marker before each."""
    out, lines, i = [], page.read_text().split("\n"), 0
    while i < len(lines):
        m = re.match(r"^(```+|~~~+)\s*(\S*)", lines[i])
        if not m:
            i += 1
            continue
        fence, lang = m.groups()
        j = i + 1
        while not lines[j].startswith(fence):
            j += 1
        marker = NOT_RUN.match(lines[i - 1]) if i else None
        out.append(Block(page, i + 1, lang, "\n".join(lines[i + 1 : j]), marker and marker[1]))
        i = j + 1
    return out


ALL = [b for page in PAGES for b in blocks(page)]


@pytest.fixture(scope="session")
def example_inputs(tmp_path_factory):
    from example_inputs import write_all

    folder = tmp_path_factory.mktemp("example_inputs")
    write_all(folder)
    # the bad-input example: a PNG cut short
    (folder / "scan.png").write_bytes((folder / "dem.png").read_bytes()[:300])
    return folder


def commands(body: str):
    """The shell lines of a block: comments and blank lines dropped, continuations joined."""
    text = re.sub(r"\\\n\s*", " ", body)
    for line in text.split("\n"):
        line = line.strip()
        if line and not line.startswith("#"):
            yield line


def run_line(line: str, cwd: Path) -> tuple[int, str]:
    """Run one shell line in ``cwd``: a plain ``surfopt`` call in-process, the rest by bash."""
    from surfopt.cli import cli

    words = shlex.split(line, comments=True)
    if words and words[0] == "surfopt" and not SHELL_SYNTAX.search(line.split("#")[0]):
        old = os.getcwd()
        os.chdir(cwd)
        try:
            res = CliRunner().invoke(cli, words[1:], prog_name="surfopt")
        finally:
            os.chdir(old)
        out = res.output
        if res.exception is not None and not isinstance(res.exception, SystemExit):
            out += "".join(traceback.format_exception(res.exception))
        return res.exit_code, out
    env = dict(os.environ, PATH=f"{Path(sys.executable).parent}{os.pathsep}{os.environ['PATH']}")
    proc = subprocess.run(
        ["bash", "-euo", "pipefail", "-c", line],
        cwd=cwd,
        env=env,
        capture_output=True,
        text=True,
        timeout=120,
    )
    return proc.returncode, proc.stdout + proc.stderr


def run_block(block: Block, cwd: Path, namespace: dict) -> None:
    if block.lang == "python":
        old = os.getcwd()
        os.chdir(cwd)
        try:
            exec(compile(block.body, str(block), "exec"), namespace)
        finally:
            os.chdir(old)
        return
    if block.lang == "sh":
        # Variables set on one line are used on the next: run a block with shell syntax whole.
        if any(SHELL_SYNTAX.search(c.split("#")[0]) for c in commands(block.body)):
            rc, out = run_line(block.body, cwd)
            assert rc == 0, f"{block}: exit {rc}\n{out}"
            return
        for line in commands(block.body):
            rc, out = run_line(line, cwd)
            assert rc == 0, f"{block}: `{line}` exited {rc}\n{out}"
        return
    # console: "$ command" lines, each followed by lines its output must contain
    steps = re.split(r"^\$ ", block.body, flags=re.M)[1:]
    assert steps, f"{block}: a console block without a `$ ` command"
    for step in steps:
        line, *expected = step.split("\n")
        rc, out = run_line(line, cwd)
        for want in filter(None, (e.strip() for e in expected)):
            assert want in out, f"{block}: `{line}` did not print\n  {want}\nit printed\n{out}"
        if any("error:" in e for e in expected):
            assert rc != 0, f"{block}: `{line}` printed an error but exited 0"
        else:
            assert rc == 0, f"{block}: `{line}` exited {rc}\n{out}"


RUN_PAGES = sorted({b.page for b in ALL if b.lang in RUN_LANGS and b.not_run is None})


@pytest.mark.parametrize("page", RUN_PAGES, ids=lambda p: str(p.relative_to(ROOT)))
def test_page_examples_run(page, example_inputs, tmp_path):
    """Every runnable block of the page, in order, in one copy of the example inputs."""
    cwd = tmp_path / "examples"
    shutil.copytree(example_inputs, cwd)
    namespace: dict = {"__name__": "__docs__"}
    for block in blocks(page):
        if block.lang in RUN_LANGS and block.not_run is None:
            run_block(block, cwd, namespace)


def test_every_block_is_labelled():
    """A fence holding a command says what it is, so that none escapes the run above."""
    for b in ALL:
        assert b.lang in RUN_LANGS | INERT_LANGS, f"{b}: fence language {b.lang!r}"
        if b.lang in INERT_LANGS - {"text"}:
            continue
        if b.lang == "text":
            # a synopsis (options in brackets) or a diagram, never a command to copy
            for line in commands(b.body):
                assert not line.startswith("surfopt ") or "[" in line or "(" in line, (
                    f"{b}: a surfopt command in a text block: {line}"
                )


def _subcommand_options(cmd: click.Command) -> set[str]:
    names = {"--help", "-h"}
    for p in cmd.params:
        names.update(getattr(p, "opts", []))
        names.update(getattr(p, "secondary_opts", []))
    return names


def _simple_commands(line: str):
    """The simple commands of a shell line (split at ``&&``, ``;`` and ``|``), assignments
    skipped."""
    lex = shlex.shlex(line, posix=True, punctuation_chars=";&|")
    lex.whitespace_split, lex.commenters = True, "#"
    words: list[str] = []
    for tok in [*lex, ";"]:
        if tok in (";", "&&", "|", "||", "&"):
            while words and re.match(r"^\w+=", words[0]):
                words.pop(0)
            if words:
                yield words
            words = []
        else:
            words.append(tok)


def test_blocks_not_run_are_few_and_still_parse():
    """The marked blocks are few, and their surfopt commands use real commands and options."""
    from surfopt.cli import cli

    marked = [b for b in ALL if b.not_run is not None]
    assert 0 < len(marked) <= MAX_NOT_RUN, [str(b) for b in marked]
    makefile = (ROOT / "Makefile").read_text()
    checked = 0
    for b in marked:
        assert b.lang in RUN_LANGS, f"{b}: only runnable blocks are marked"
        for line in commands(b.body):
            for words in _simple_commands(line):
                if words[0] == "make":
                    for target in words[1:]:
                        assert re.search(rf"^{re.escape(target)}:", makefile, re.M), (
                            f"{b}: no make target {target!r}"
                        )
                    checked += 1
                elif words[0] == "surfopt":
                    sub = cli.commands.get(words[1])
                    assert sub is not None, f"{b}: no command surfopt {words[1]}"
                    known = _subcommand_options(sub)
                    for w in words[2:]:
                        if w.startswith("-") and not re.fullmatch(r"-?\d[\d.e-]*", w):
                            assert w.split("=")[0] in known, f"{b}: surfopt {words[1]} {w}?"
                    res = CliRunner().invoke(cli, [words[1], "--help"])
                    assert res.exit_code == 0, res.output
                    checked += 1
                elif words[0].endswith("python") and len(words) > 1:
                    assert (ROOT / words[1]).is_file(), f"{b}: no script {words[1]}"
                    checked += 1
    assert checked >= len(marked)


#: Tracker citations: "issue 12", "Issue #14", "#14", "task 3", "PR 7".
TRACKER = re.compile(r"\b(issues?|task|PR|pull request)\s*#?\d+|(?<![\w&/])#\d+\b", re.I)


def _user_texts():
    for page in [*PAGES, *DOCS.glob("compare/**/*.md"), *DOCS.glob("paper/**/*.md")]:
        yield str(page.relative_to(ROOT)), page.read_text()
    from surfopt.cli import cli

    for name in cli.commands:
        yield f"surfopt {name} --help", CliRunner().invoke(cli, [name, "--help"]).output
    yield "surfopt methods", CliRunner().invoke(cli, ["methods"]).output


def test_no_tracker_numbers_in_user_documentation():
    for where, text in _user_texts():
        for k, line in enumerate(text.split("\n"), 1):
            m = TRACKER.search(line)
            assert m is None, f"{where}:{k}: {m[0]!r} cites the tracker: {line.strip()}"


def test_tracker_pattern():
    for bad in ("issue 12 asked", "Issue #14", "see #3", "task 3", "(PR 7)"):
        assert TRACKER.search(bad), bad
    for ok in ("# Title", "issues of the format", "n = 14", "C# code", "&#8212;", "colour #fff"):
        assert not TRACKER.search(ok), ok


def test_methods_listing_says_what_the_default_does():
    """`surfopt methods` describes the default as it runs: greedy seeds + local search, no OAX
    unless the population is 2 or more."""
    from surfopt.cli import cli

    out = CliRunner().invoke(cli, ["methods"]).output
    entry = re.search(r"^ega \(default\).*?(?=^\S)", out, re.M | re.S)
    assert entry, out
    line = " ".join(entry[0].split())
    assert "greedy" in line and "local search" in line
    assert "population >= 2" in line or "population 2" in line
    assert "2-D orthogonal crossover" not in out


def test_api_reference_names_exist_and_cite_no_tracker():
    """Every object the API page documents imports, and its docstring speaks to users."""
    import importlib
    import inspect

    module = None
    api = (DOCS / "manual" / "api.md").read_text()
    found = 0
    for line in api.split("\n"):
        m = re.match(r"\.\. (currentmodule|autofunction|autoclass|autoexception):: (\S+)", line)
        if not m:
            continue
        if m[1] == "currentmodule":
            module = importlib.import_module(m[2])
            continue
        obj = getattr(module, m[2])
        doc = inspect.getdoc(obj) or ""
        assert doc, f"{m[2]} has no docstring to render"
        hit = TRACKER.search(doc)
        assert hit is None, f"{module.__name__}.{m[2]}: {hit[0]!r} cites the tracker"
        found += 1
    assert found >= 10
