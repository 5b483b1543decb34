"""Every command in the README's ``sh`` code blocks works: exit status 0.

The README is read when the tests run, so a command added there is tested without more ado.  Each
line of a block is a command (``&&`` chains kept); the ``./in-env`` prefix is dropped (the tests
run inside the stack already), ``hypoflow`` is this interpreter's ``-m hypoflow``, and the
hypoflow commands run in a temporary directory, so that their ``--out results/...`` land there.
A command whose comment holds ``[tests: OPTIONS]`` runs with those options in place of its own
(the meshes of the large ones coarsened, as the README says next to them).  Skipped, each with
its reason: ``pytest`` itself (these are its tests), and ``docker`` lines where docker is absent.
"""

from __future__ import annotations

import re
import shlex
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

TOP = Path(__file__).resolve().parent.parent
README = TOP / "README.md"

#: ``[tests: --h 0.05]`` in a command's comment: the options the tests give it instead
SUBSTITUTE = re.compile(r"\[tests: ([^\]]*)\]")


def readme_commands() -> list[str]:
    """The command lines of the README's ``sh`` blocks, as written (comments included)."""
    commands, inside = [], False
    for line in README.read_text().splitlines():
        if line.startswith("```"):
            inside = line.strip() == "```sh" if not inside else False
        elif inside and line.strip() and not line.lstrip().startswith("#"):
            commands.append(line.strip())
    return commands


def substituted(words: list[str], options: list[str]) -> list[str]:
    """``words`` with each ``--option value`` of ``options`` in place of the command's own (or
    added)."""
    words = list(words)
    for name, value in zip(options[::2], options[1::2], strict=True):
        if name in words:
            words[words.index(name) + 1] = value
        else:
            words += [name, value]
    return words


def prepared(line: str) -> tuple[str, str | None]:
    """The shell command the test runs for README ``line``, and why it is skipped (or None)."""
    code, comment = (re.split(r"\s+#\s", line, maxsplit=1) + [""])[:2]
    if code.startswith("docker "):  # as written, in the checkout its -v "$PWD" mounts
        return code, None if shutil.which("docker") else "docker is not installed here"
    substitute = SUBSTITUTE.search(comment)
    parts = []
    for part in code.split("&&"):
        words = shlex.split(part)
        if words[:1] == ["./in-env"]:
            words = words[1:]
        if substitute is not None:
            words = substituted(words, shlex.split(substitute.group(1)))
        # the checkout's files a command reads (meshes/…), from the directory the test runs in
        words = [str(TOP / w) if "/" in w and (TOP / w).is_file() else w for w in words]
        at = words.index("hypoflow") if "hypoflow" in words else None
        if at is not None and at <= 3:  # the command, or what mpirun -n N starts
            words[at : at + 1] = [sys.executable, "-m", "hypoflow"]
        parts.append(shlex.join(words))
    if any(shlex.split(part)[:1] == ["pytest"] for part in parts):
        return code, "the tests themselves"
    return " && ".join(parts), None


COMMANDS = readme_commands()


def test_the_readme_has_commands() -> None:
    """The parser finds the blocks, and every ``[tests: ...]`` says what it substitutes."""
    assert len(COMMANDS) >= 20, COMMANDS
    for line in COMMANDS:
        found = SUBSTITUTE.search(line)
        if found is not None:
            options = shlex.split(found.group(1))
            assert options and len(options) % 2 == 0, line
            assert all(name.startswith("--") for name in options[::2]), line


@pytest.mark.slow
@pytest.mark.parametrize("line", COMMANDS, ids=[f"{i:02d}" for i in range(len(COMMANDS))])
def test_a_readme_command_works(line: str, tmp_path: Path) -> None:
    command, skip = prepared(line)
    if skip is not None:
        pytest.skip(skip)
    # hypoflow's results in a directory of their own; the checkout's tools (ruff, mypy, docker)
    # in the checkout
    cwd = tmp_path if "-m hypoflow" in command else TOP
    words = shlex.split(command)
    out = TOP / words[words.index("--out") + 1] if "--out" in words and cwd == TOP else None
    if out is not None and out.exists():
        pytest.skip(f"{out} exists: the command would not replace it")
    try:
        done = subprocess.run(
            ["bash", "-c", command], cwd=cwd, capture_output=True, text=True, timeout=900
        )
    finally:
        if out is not None and out.exists():
            shutil.rmtree(out)  # the result this test made in the checkout
    assert done.returncode == 0, (command, done.stdout[-2000:], done.stderr[-3000:])
