"""The README and the manual stay true: every code block runs, the manual builds without a warning.

Every fenced code block of ``README.md``, ``docs/*.md`` and ``docs/manual/*.md`` has a language
(``bash``, ``python``, ``json``, ``text``) and is checked by it, in a fresh folder per page
(``examples``, ``src``, ``ssp`` and ``build`` of the repository linked into it, read only), in
the page's order:

- ``bash``: run with ``bash -e`` (the package's commands on ``PATH``), each command must succeed;
- ``python``: run in a subprocess;
- ``json``: parsed; a vehicle file (``"lift_parts"``) is validated as one;
- ``text``: output or a listing, not run.

An HTML comment on the line before a block changes that; the test understands these markers:

- ``<!-- docs-test: long (why) -->``: too slow to run here (an install, a 10 s co-simulation,
  a full Table 9). Its commands are still checked without running: every ``flexvehicle`` and
  ``flexcosim`` command line must parse with the real argument parser (so an option that is
  renamed or removed fails the test), ``python`` blocks must compile, and the files and folders
  it names must exist. The reason says which test runs the same thing, where one does.
- ``<!-- docs-test: illustrative (why) -->``: not meant to be run as written (it changes the
  user's home folder, needs a network); ``bash -n`` / ``compile`` only.
- ``<!-- docs-test: file NAME -->``: the block's text is written to ``NAME`` in the page's folder
  (for the blocks after it), after the checks of its language.

And across all pages, two different commands do not write the same output folder (so the
examples do not overwrite each other's results).
"""

from __future__ import annotations

import json
import os
import re
import shlex
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

import pytest

from fmu_support import ROOT

#: The pages checked: the README and the manual (docs/SPEC.md is a copy of the shared
#: specification, kept as it is; its blocks are diagrams and equations).
PAGES = [ROOT / "README.md", *sorted(p for p in (ROOT / "docs").glob("*.md") if p.name != "SPEC.md"),
         *sorted((ROOT / "docs" / "manual").glob("*.md"))]
LANGUAGES = {"bash", "python", "json", "text"}
_FENCE = re.compile(r"^(?P<indent> {0,3})(?P<fence>```+|~~~+)(?P<info>[^`\n]*)$")
_MARKER = re.compile(r"^<!--\s*docs-test:\s*(?P<kind>long|illustrative|file)\b\s*(?P<argument>.*?)\s*-->\s*$")
#: Output folders by command, when ``--out`` is not given.
DEFAULT_OUT = {"fit": "results/fit", "modes": "results/modes", "simulate": "results/simulate",
               "stability": "results/stability", "ase": "results/ase", "run": "results/cosim"}


@dataclass
class Block:
    page: Path
    line: int
    language: str
    code: str
    marker: str | None = None
    argument: str = ""

    def where(self) -> str:
        return f"{self.page.relative_to(ROOT)}:{self.line}"


def blocks_of(page: Path) -> list[Block]:
    """The fenced code blocks of a Markdown page, with the marker of the line before each."""
    lines = page.read_text(encoding="utf-8").splitlines()
    blocks, index = [], 0
    while index < len(lines):
        match = _FENCE.match(lines[index])
        if not match:
            index += 1
            continue
        fence, info = match["fence"], match["info"].strip()
        start = index
        index += 1
        body = []
        while index < len(lines) and not lines[index].strip().startswith(fence):
            body.append(lines[index])
            index += 1
        index += 1
        if info.startswith("{"):       # a MyST directive (toctree, eval-rst): not a code block
            continue
        previous = next((lines[k] for k in range(start - 1, -1, -1) if lines[k].strip()), "")
        marker = _MARKER.match(previous.strip())
        blocks.append(Block(page, start + 1, info.split()[0] if info else "", "\n".join(body) + "\n",
                            marker["kind"] if marker else None, marker["argument"] if marker else ""))
    return blocks


def _commands(code: str) -> list[list[str]]:
    """The shell command lines of a bash block (continuations joined, comments dropped), each split
    into words and at ``&&`` / ``;``."""
    joined = re.sub(r"\\\n\s*", " ", code)
    commands = []
    for line in joined.splitlines():
        lexer = shlex.shlex(line, posix=True, punctuation_chars=";&|")
        lexer.whitespace_split = True
        words = list(lexer)
        current: list[str] = []
        for word in words + [";"]:
            if word in ("&&", ";", "||"):
                if current:
                    commands.append(current)
                current = []
            else:
                current.append(word)
    return commands


def _program(words: list[str]) -> tuple[str, list[str]] | None:
    """``("flexvehicle", args)`` / ``("flexcosim", args)`` of a command line, else None."""
    if words[:1] == ["flexvehicle"] or words[:3] == ["python", "-m", "flexvehicle"]:
        return "flexvehicle", words[1:] if words[0] == "flexvehicle" else words[3:]
    if words[:1] == ["flexcosim"] or words[:3] == ["python", "-m", "flexcosim"]:
        return "flexcosim", words[1:] if words[0] == "flexcosim" else words[3:]
    return None


def _parse(program: str, arguments: list[str], where: str):
    """Parse a command line with the real parser; fails the test on an unknown option."""
    if program == "flexvehicle":
        from flexvehicle.cli import build_parser
    else:
        from flexcosim.cli import build_parser
    if arguments in (["--version"], ["--help"], []):
        return None
    try:
        return build_parser().parse_args([os.path.expandvars(a) for a in arguments])
    except SystemExit as exit_:
        pytest.fail(f"{where}: `{program} {' '.join(arguments)}` does not parse (exit {exit_.code})")


def _workspace(folder: Path) -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    for name in ("examples", "src", "ssp", "build"):
        if (ROOT / name).exists():
            (folder / name).symlink_to(ROOT / name, target_is_directory=True)
    return folder


def _environment(folder: Path) -> dict:
    environment = dict(os.environ, PWD=str(folder), MPLBACKEND="Agg")
    environment["PATH"] = f"{Path(sys.executable).parent}{os.pathsep}{environment.get('PATH', '')}"
    environment.pop("PYTEST_XDIST_WORKER", None)
    return environment


def _check_without_running(block: Block, folder: Path) -> None:
    if block.language == "python":
        compile(block.code, block.where(), "exec")
        return
    if block.language != "bash":
        return
    checked = subprocess.run(["bash", "-n"], input=block.code, capture_output=True, text=True, timeout=60)
    assert checked.returncode == 0, f"{block.where()}: {checked.stderr}"
    if block.marker == "illustrative":
        return
    for words in _commands(block.code):
        found = _program(words)
        if found:
            _parse(*found, block.where())
        for word in words:  # files of the repository it names exist
            if word.startswith(("examples/", "build/VehicleA", "ssp/", "src/")) and "*" not in word:
                target = ROOT / word.split("=")[-1]
                assert target.exists() or word.startswith("build/"), f"{block.where()}: {word} does not exist"


def _run(block: Block, folder: Path) -> None:
    if block.language == "json":
        data = json.loads(block.code)
        if isinstance(data, dict) and "lift_parts" in data:
            from flexvehicle.vehicle import vehicle_from_dict

            vehicle_from_dict(data, folder)
        return
    if block.language == "text":
        return
    if "build/" in block.code and not (ROOT / "build" / "VehicleA.ssp").is_file():
        pytest.skip("build/ is not built (python build.py)")
    if block.language == "python":
        command = [sys.executable, "-c", block.code]
    else:
        for words in _commands(block.code):
            found = _program(words)
            if found:
                _parse(*found, block.where())
        if _run_in_process(block, folder):
            return
        command = ["bash", "-e", "-o", "pipefail", "-c", block.code]
    completed = subprocess.run(command, capture_output=True, text=True, cwd=folder,
                               env=_environment(folder), timeout=600)
    assert completed.returncode == 0, (f"{block.where()} failed (exit {completed.returncode}):\n"
                                       f"{block.code}\n{completed.stdout[-2000:]}\n{completed.stderr[-2000:]}")


#: What keeps a bash block in bash: shell syntax beyond plain command lines and ``&&`` / ``;``.
_SHELL = re.compile(r"[|<>$`(){}*?~]|\|\||^\s*\w+=", re.MULTILINE)


def _run_in_process(block: Block, folder: Path) -> bool:
    """Run a bash block of ``flexvehicle`` command lines only in this process, one command after
    the other as ``bash -e`` would (tests/cli_support.py's :func:`run_cli`: the console script's
    entry point, the same exit code and output, in the page's folder and environment); a
    subprocess costs 0.5-0.8 s of start-up per command. Returns False, running nothing, for any
    other block: shell syntax, ``flexcosim`` (it loads FMUs), ``--version`` / ``--help`` and
    ``python -m`` (their start-up is what they show); those run in bash. The console scripts
    themselves run as installed in tests/test_new_user.py and in the blocks bash runs."""
    from cli_support import run_cli

    commands = _commands(block.code)
    if not commands or _SHELL.search(re.sub(r"#.*", "", block.code)):
        return False
    if any(words[0] != "flexvehicle" or {"--version", "--help", "-h"} & set(words) for words in commands):
        return False
    environment = _environment(folder)
    for words in commands:
        completed = run_cli("flexvehicle", *words[1:], cwd=folder, env=environment, timeout=600)
        assert completed.returncode == 0, (f"{block.where()}: `{' '.join(words)}` failed (exit "
                                           f"{completed.returncode}):\n{completed.stdout[-2000:]}\n"
                                           f"{completed.stderr[-2000:]}")
    return True


@pytest.mark.parametrize("page", PAGES, ids=[str(p.relative_to(ROOT)) for p in PAGES])
def test_every_code_block_runs(page, tmp_path):
    folder = _workspace(tmp_path / "work")
    for block in blocks_of(page):
        assert block.language in LANGUAGES, f"{block.where()}: a code block needs a language of {sorted(LANGUAGES)}"
        if block.marker in ("long", "illustrative"):
            assert block.argument, f"{block.where()}: say why the block is {block.marker}"
            _check_without_running(block, folder)
        else:
            _run(block, folder)
        if block.marker == "file":
            (folder / block.argument).write_text(block.code, encoding="utf-8")


def test_the_examples_do_not_overwrite_each_others_results():
    writers: dict[str, set] = {}
    for page in PAGES:
        for block in blocks_of(page):
            if block.language != "bash" or block.marker == "illustrative":
                continue
            for words in _commands(block.code):
                found = _program(words)
                if not found or not found[1] or found[1][0] not in DEFAULT_OUT or "--help" in found[1]:
                    continue
                arguments = found[1]
                if "--out" in arguments:
                    at = arguments.index("--out")
                    out, arguments = arguments[at + 1], arguments[:at] + arguments[at + 2:]
                else:
                    out = DEFAULT_OUT[arguments[0]]
                writers.setdefault(out, set()).add(" ".join([found[0], *arguments]))
    shared = {out: commands for out, commands in writers.items() if len(commands) > 1}
    assert not shared, shared


def test_the_markers_are_understood():
    page = ROOT / "docs" / "manual" / "getting-started.md"
    kinds = {block.marker for p in PAGES for block in blocks_of(p)}
    assert {"long", "file"} <= kinds
    assert any(block.marker == "long" for block in blocks_of(page))
    assert _commands("a --x 1 \\\n   --y 2   # note\nb && c; d\n") == [["a", "--x", "1", "--y", "2"], ["b"], ["c"], ["d"]]


def test_the_readme_is_a_landing_page():
    readme = (ROOT / "README.md").read_text(encoding="utf-8")
    assert len(readme.splitlines()) <= 250
    for link in re.findall(r"\]\(((?:docs)/[^)#]+)", readme):
        assert (ROOT / link).is_file(), link
    assert "python3 -m venv" in readme and "C compiler" in readme
    image = re.search(r"!\[[^\]]+\]\(([^)]+)\)", readme)
    assert image and (ROOT / image[1]).is_file()


def test_every_manual_page_is_in_the_manual():
    index = (ROOT / "docs" / "index.md").read_text(encoding="utf-8")
    assert ":glob:" in index and "manual/*" in index


def test_the_manual_builds_without_warnings(tmp_path):
    """Sphinx (MyST, numpydoc, autodoc) with -W: a broken reference, a bad docstring, a page
    missing from the toctree is an error. The dummy builder reads and resolves everything and
    writes no HTML, which keeps it quick."""
    # no skip when Sphinx is missing: the test extra installs it (pip install -e ".[test]"), so CI has it
    completed = subprocess.run([sys.executable, "-m", "sphinx", "-W", "--keep-going", "-q", "-b", "dummy",
                                "-d", str(tmp_path / "doctrees"), str(ROOT / "docs"), str(tmp_path / "out")],
                               capture_output=True, text=True, timeout=600)
    assert completed.returncode == 0, completed.stdout + completed.stderr
