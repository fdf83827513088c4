"""Every command README.md and RESULTS.md show names a program that exists and only flags that program accepts.

The commands are read from the files themselves: its ``bash`` blocks (``\\`` continuations joined, ``#`` comments cut),
``$ ``-prompted lines of its output blocks, and inline code spans, wherever they start with one of the project's
programs (``ebeac-*``, ``python -m MODULE``, ``python PATH.py``). Each program's ``--help`` is run once; a flag a
file gives that the help does not list (a renamed or removed flag) fails, naming the file and line. Flags after a
lone ``--`` belong to another program (``time_to_success.py ... -- EXTRA ebeac-train FLAGS``) and are checked
against that one when it is named, else skipped.
"""

from __future__ import annotations

import importlib.util
import re
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
DOCS = ("README.md", "RESULTS.md")
SCRIPTS = ("ebeac-train", "ebeac-eval", "ebeac-expert", "ebeac-sweep", "ebeac-plot", "ebeac-report")
_PROGRAMS = "|".join(SCRIPTS) + r"|python3? -m [\w.]+|python3? [\w./-]+\.py|bash [\w./-]+\.sh"
_PROGRAM = re.compile(r"(?:^|&& |; )((?:" + _PROGRAMS + r")\b)(.*)")
_FLAG = re.compile(r"(?<![\w-])(--[a-z][a-z0-9-]*)")


def readme_commands(text: str, name: str = "README.md") -> list[tuple[str, str, str]]:
    """``("FILE line N", program, the rest of the line)`` for every command of a Markdown file (the module doc)."""
    out: list[tuple[str, str, str]] = []
    lines = text.splitlines()
    fence: str | None = None
    i = 0
    while i < len(lines):
        number, line = i + 1, lines[i]
        i += 1
        if line.startswith("```"):
            fence = line[3:].strip() if fence is None else None
            continue
        if fence == "bash":
            while line.endswith("\\") and i < len(lines):
                line, i = line[:-1] + " " + lines[i].strip(), i + 1
            candidates = [re.split(r"\s+#", line, maxsplit=1)[0]]
        elif fence is not None:
            candidates = [line[2:]] if line.startswith("$ ") else []
        else:
            candidates = re.findall(r"`([^`]+)`", line)
        for code in candidates:
            for program, rest in _PROGRAM.findall(code.strip()):
                out.append((f"{name} line {number}", program, rest.split(" && ")[0]))
    return out


def help_command(program: str) -> list[str]:
    if program.startswith("ebeac-"):
        return [str(Path(sys.executable).with_name(program)), "--help"]
    words = program.split()
    return [sys.executable, *words[1:], "--help"]


def missing(program: str) -> str | None:
    """Why ``program`` cannot run here (no such script, module or console script), or None."""
    words = program.split()
    if program.startswith("ebeac-"):
        found = Path(sys.executable).with_name(program).is_file()
    elif words[0] == "bash":
        found = (ROOT / words[1]).is_file()
    elif words[1] == "-m":
        found = importlib.util.find_spec(words[2]) is not None
    else:
        found = (ROOT / words[1]).is_file()
    return None if found else f"`{program}` does not exist"


def accepted_flags(program: str) -> set[str] | str:
    """The long flags ``program --help`` lists, or why they could not be read."""
    if why := missing(program):
        return why
    result = subprocess.run(help_command(program), cwd=ROOT, capture_output=True, text=True, timeout=300)
    if result.returncode != 0:
        return f"`{program} --help` exited {result.returncode}: {result.stderr.strip().splitlines()[-1:]}"
    return set(_FLAG.findall(result.stdout)) | {"--help"}


@pytest.fixture(scope="module")
def commands():
    found = [c for name in DOCS for c in readme_commands((ROOT / name).read_text(), name)]
    # --help only where a file gives flags: a script without options (probe_set_down.py) would run instead
    # and not for a bash script (no --help convention: its flags are left unchecked, its file is checked)
    with_flags = {p for _, p, rest in found if _FLAG.search(rest) and not p.startswith("bash ")}
    with_flags = sorted(with_flags | {"ebeac-train"})
    with ThreadPoolExecutor(max_workers=2) as pool:
        flags = dict(zip(with_flags, pool.map(accepted_flags, with_flags)))
    for program in {p for _, p, _ in found} - set(flags):
        flags[program] = missing(program) or (None if program.startswith("bash ") else set())
    return found, flags


def problems(found: list[tuple[str, str, str]], flags: dict[str, set[str] | str | None]) -> list[str]:
    """One line per command naming a missing program or a flag its program does not list."""
    out = []
    for where, program, rest in found:
        if isinstance(flags[program], str):
            out.append(f"{where}: {flags[program]}")
            continue
        if flags[program] is None:  # a bash script: its file exists, its arguments are its own
            continue
        own, _, other = f" {rest} ".partition(" -- ")
        checks = [(program, own)]
        if "ebeac-train" in program or "time_to_success" in program:
            checks.append(("ebeac-train", other))  # the extra flags go to ebeac-train
        for prog, part in checks:
            for flag in _FLAG.findall(part):
                if flag not in flags[prog]:
                    out.append(f"{where}: `{program}{rest}`: {flag} is not in `{prog} --help`")
    return out


def test_readme_commands_use_existing_programs_and_flags(commands):
    found, flags = commands
    assert not (bad := problems(found, flags)), "\n".join(bad)


def test_the_reader_finds_the_readmes_main_commands(commands):
    """The reader is not vacuous: it finds the README's two quick-start programs, the sweeps, the report and
    the benchmarks, and it catches a made-up flag."""
    found, flags = commands
    programs = {p for _, p, _ in found}
    assert {"ebeac-train", "ebeac-sweep", "ebeac-report", "ebeac-plot", "ebeac-expert", "ebeac-eval"} <= programs
    assert sum(p.startswith("python benchmarks/") for p in programs) >= 10
    assert {"bash sweeps/v1.sh", "bash results/v1-main/make.sh"} <= programs
    assert any(p == "ebeac-train" and rest.strip() == "--heuristics distance,alignment,grasp" for _, p, rest in found)
    assert "--heuristics" in flags["ebeac-train"] and "--no-such-flag" not in flags["ebeac-train"]
    made_up = readme_commands("```bash\nebeac-train --no-such-flag 1 \\\n    --seed 2   # a comment --not-a-flag\n```")
    assert made_up == [("README.md line 2", "ebeac-train", " --no-such-flag 1  --seed 2")]
    assert problems(made_up, flags) == [
        "README.md line 2: `ebeac-train --no-such-flag 1  --seed 2`: --no-such-flag is not in `ebeac-train --help`"
    ]
    gone = readme_commands("`python benchmarks/no_such_benchmark.py`, `python -m no_such_module`, `bash no.sh -x`.")
    assert problems(gone, {p: missing(p) or set() for _, p, _ in gone}) == [
        "README.md line 1: `python benchmarks/no_such_benchmark.py` does not exist",
        "README.md line 1: `python -m no_such_module` does not exist",
        "README.md line 1: `bash no.sh` does not exist",
    ]
