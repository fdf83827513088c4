"""Every command README.md and RESULTS.md show names a program that exists and only flags that program accepts.

The commands are read from the files themselves: their ``bash`` blocks (``\\`` continuations joined, ``#`` comments
cut), ``$ ``-prompted lines of their output blocks, and inline code spans (paired within a paragraph, so a span may
run over a line break), wherever one of the project's programs (``ebeac-*``, ``python -m MODULE``, ``python
PATH.py``, ``bash PATH.sh``) starts a command: at the start, after ``&&``, ``;``, ``|`` or ``do``, and after the
prefixes ``nice -n N``, ``nohup``, ``time``, ``timeout [-s SIG] N`` and ``VAR=value``. Each program's ``--help`` is
run once (only where a file gives it flags: a script without options would run instead), and the flags on its option
lines are what it accepts; a flag a file gives that is not among them (a renamed or removed flag) fails, naming the
file and line. ``time_to_success.py``'s flags after a lone ``--`` are ``ebeac-train``'s (``-- EXTRA ebeac-train
FLAGS``); other programs' flags after one are not checked. A bash script's file must exist; its arguments are its
own and are not checked.

The ``ebeac-train`` and ``ebeac-sweep`` commands are also checked for their values: each is parsed by its program's
own parser and validated as the program validates it before training (its preset, config, sweep file and grid, env
id and heuristic set), so a renamed algo, preset, env or heuristic, a sweep file gone, or a value of the wrong type
fails too. A choice (``--algo {sac,ebeac}``) is checked as each of its commands. Commands with a slot (``<file>``,
``RUN_DIR``, ``$X``), ``--resume`` (its run is not in a clone) or ``--help`` are not run as shown and are left out
of this check.
"""

from __future__ import annotations

import contextlib
import importlib.util
import io
import os
import re
import shlex
import subprocess
import sys
import tomllib
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
DOCS = ("README.md", "RESULTS.md")
SCRIPTS = ("ebeac-train", "ebeac-eval", "ebeac-expert", "ebeac-sweep", "ebeac-plot", "ebeac-report")
_PROGRAMS = "|".join(SCRIPTS) + r"|python3? -m [\w.]+|python3? [\w./-]+\.py|bash [\w./-]+\.sh"
_PREFIX = r"(?:(?:nice -n -?\d+|nohup|time|timeout(?: -s \w+)? \d+\w?|[A-Z_][A-Z0-9_]*=\S*) )*"
_PROGRAM = re.compile(r"(?:^|&& |; |\| |\bdo )" + _PREFIX + r"((?:" + _PROGRAMS + r")\b)([^;&|]*)")
_FLAG = re.compile(r"(?<![\w-])(--[a-z][a-z0-9-]*)")


def _commands_in(code: str) -> list[tuple[str, str]]:
    return _PROGRAM.findall(code.strip())


def readme_commands(text: str, name: str = "README.md") -> list[tuple[str, str, str]]:
    """``("FILE line N", program, the rest of its command)`` for every command of a Markdown file (the module doc)."""
    out: list[tuple[str, str, str]] = []
    lines = text.splitlines()
    fence: str | None = None
    paragraph: list[tuple[int, str]] = []

    def spans() -> None:  # the inline code spans of the paragraph so far, paired across its lines
        joined = "\n".join(line for _, line in paragraph)
        for match in re.finditer(r"`([^`]+)`", joined):
            number = paragraph[0][0] + joined.count("\n", 0, match.start())
            for program, rest in _commands_in(match.group(1).replace("\n", " ")):
                out.append((f"{name} line {number}", program, rest))
        paragraph.clear()

    i = 0
    while i < len(lines):
        number, line = i + 1, lines[i]
        i += 1
        if line.startswith("```"):
            spans()
            fence = line[3:].strip() if fence is None else None
            continue
        if fence is None:
            if line.strip():
                paragraph.append((number, line))
            else:
                spans()
            continue
        if fence == "bash":
            while line.endswith("\\") and i < len(lines):
                line, i = line[:-1] + " " + lines[i].strip(), i + 1
            code = re.split(r"(?:^|\s+)#", line, maxsplit=1)[0]
        else:
            code = line[2:] if line.startswith("$ ") else ""
        out += [(f"{name} line {number}", program, rest) for program, rest in _commands_in(code)]
    spans()
    return out


def _entry_point(program: str) -> str | None:
    """``module:function`` of console script ``program`` in pyproject.toml, or None."""
    return tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["scripts"].get(program)


def _console_script(program: str) -> list[str] | None:
    """How to run this checkout's ``program``: the console script beside this Python (the venv's), else its entry
    point through this Python (never another install's script found on PATH); None if pyproject has no such one."""
    if (target := _entry_point(program)) is None:
        return None
    beside = Path(sys.executable).with_name(program)
    if beside.is_file():
        return [str(beside)]
    module, function = target.split(":")
    return [sys.executable, "-c", f"import sys; from {module} import {function}; sys.exit({function}())"]


def missing(program: str) -> str | None:
    """Why ``program`` cannot run here (no such console script, module or script file), or None."""
    words = program.split()
    if program.startswith("ebeac-"):
        found = _console_script(program) is not None
    elif words[1] == "-m":
        try:
            found = importlib.util.find_spec(words[2]) is not None
        except ImportError:  # a dotted name whose parent package is missing
            found = False
    else:
        found = (ROOT / words[1]).is_file()
    return None if found else f"`{program}` does not exist"


def option_flags(help_text: str) -> set[str]:
    """The long flags on the option lines of an argparse ``--help`` (``  -s, --seed SEED   help ...``), not the ones
    its prose mentions."""
    flags = set()
    for line in help_text.splitlines():
        if line.startswith("  -"):
            flags |= set(_FLAG.findall(re.split(r"(?<=\S)  +", line.strip(), maxsplit=1)[0] + " "))
    return flags


def accepted_flags(program: str) -> set[str] | str:
    """The long flags ``program --help`` lists, or why they could not be read."""
    if why := missing(program):
        return why
    words = program.split()
    command = _console_script(program) if program.startswith("ebeac-") else [sys.executable, *words[1:]]
    env = {**os.environ, "COLUMNS": "200"}  # one option per line, whatever the terminal
    result = subprocess.run([*command, "--help"], cwd=ROOT, capture_output=True, text=True, timeout=300, env=env)
    if result.returncode != 0:
        return f"`{program} --help` exited {result.returncode}: {result.stderr.strip().splitlines()[-1:]}"
    return option_flags(result.stdout) | {"--help"}


@pytest.fixture(scope="module")
def commands():
    found = [c for name in DOCS for c in readme_commands((ROOT / name).read_text(), name)]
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
        if "time_to_success" in program:  # its flags after a lone -- go to ebeac-train
            checks.append(("ebeac-train", other))
        for prog, part in checks:
            for flag in _FLAG.findall(part):
                if flag not in flags[prog]:
                    out.append(f"{where}: `{program}{rest.rstrip()}`: {flag} is not in `{prog} --help`")
    return out


def test_readme_and_results_commands_use_existing_programs_and_flags(commands):
    found, flags = commands
    assert not (bad := problems(found, flags)), "\n".join(bad)


def test_the_reader_finds_the_commands_and_catches_bad_ones(commands):
    """The reader is not vacuous: it finds the README's main command and each kind of program, and it catches a
    made-up flag (in a block, in a span over a line break, after a prefix), a flag only the help's prose names, and
    a missing program."""
    found, flags = commands
    programs = {p for _, p, _ in found}
    assert set(SCRIPTS) <= programs
    assert sum(p.startswith("python benchmarks/") for p in programs) >= 10
    assert any(p.startswith("python -m ") for p in programs) and any(p.startswith("bash ") for p in programs)
    assert any(p == "ebeac-train" and rest.strip() == "--heuristics distance,alignment,grasp" for _, p, rest in found)
    assert "--heuristics" in flags["ebeac-train"] and "--no-such-flag" not in flags["ebeac-train"]
    made_up = readme_commands(
        "```bash\nebeac-train --no-such-flag 1 \\\n    --seed 2   # a comment --not-a-flag\n```\n"
        "Then `nice -n 19 ebeac-sweep\nsweeps/x.yaml --no-sweep-flag` and `X=1 timeout -s INT 9 ebeac-eval --q-check`."
    )
    assert made_up == [
        ("README.md line 2", "ebeac-train", " --no-such-flag 1  --seed 2"),
        ("README.md line 5", "ebeac-sweep", " sweeps/x.yaml --no-sweep-flag"),
        ("README.md line 6", "ebeac-eval", " --q-check"),
    ]
    assert problems(made_up[:2], flags | {"ebeac-sweep": accepted_flags("ebeac-sweep")}) == [
        "README.md line 2: `ebeac-train --no-such-flag 1  --seed 2`: --no-such-flag is not in `ebeac-train --help`",
        "README.md line 5: `ebeac-sweep sweeps/x.yaml --no-sweep-flag`: --no-sweep-flag is not in `ebeac-sweep --help`",
    ]
    module, function = _entry_point("ebeac-train").split(":")  # the fallback where no console script is beside Python
    code = f"import sys; from {module} import {function}; sys.exit({function}())"
    via = subprocess.run([sys.executable, "-c", code, "--help"], cwd=ROOT, capture_output=True, text=True, timeout=300,
                         env={**os.environ, "COLUMNS": "200"})  # fmt: skip
    assert via.returncode == 0 and option_flags(via.stdout) | {"--help"} == flags["ebeac-train"]
    prose = "usage: x [-h] [--seed SEED]\n\noptions:\n  -h, --help   show this\n  --seed SEED  see also --precision\n"
    assert option_flags(prose) == {"--help", "--seed"}
    gone = readme_commands("`python benchmarks/no_such_benchmark.py`, `python -m no_such.module`, `bash no.sh -x`.")
    assert problems(gone, {p: missing(p) or set() for _, p, _ in gone}) == [
        "README.md line 1: `python benchmarks/no_such_benchmark.py` does not exist",
        "README.md line 1: `python -m no_such.module` does not exist",
        "README.md line 1: `bash no.sh` does not exist",
    ]


_PLACEHOLDER = re.compile(r"[{}<>$]|\b[A-Z][A-Z_]{2,}\b")
"""A command that shows a slot (``<spec.yaml>``, ``RUN_DIR``, ``PORT``) or a variable (a choice is expanded first)."""
_CHOICE = re.compile(r"\{([\w.:-]+(?:,[\w.:-]+)+)\}")


def expand_choices(rest: str) -> list[str]:
    """``--algo {sac,ebeac} --seed 1`` -> ``["--algo sac --seed 1", "--algo ebeac --seed 1"]`` (every choice)."""
    match = _CHOICE.search(rest)
    if match is None:
        return [rest]
    return [x for choice in match.group(1).split(",") for x in expand_choices(rest[: match.start()] + choice
                                                                                  + rest[match.end():])]  # fmt: skip


def _parse(parser, words: list[str]):
    """``parser.parse_args(words)``, or ``ValueError`` with argparse's own one-line error."""
    err = io.StringIO()
    try:
        with contextlib.redirect_stderr(err):
            return parser.parse_args(words)
    except SystemExit:
        raise ValueError(err.getvalue().strip().splitlines()[-1]) from None


def _train_pairs(rest: str) -> set[tuple[str, str, str]]:
    """What ``ebeac-train`` checks before it builds anything, for the command ``ebeac-train REST``: its flags'
    values (argparse), the preset and the whole config (``TrainConfig.validate``). Returns the ``(env, heuristic
    set, algo)`` it would train; ``ValueError`` for a bad value."""
    from ebeac.config import PRESETS, TrainConfig
    from ebeac.run.cli import build_parser

    args = vars(_parse(build_parser(), shlex.split(rest)))
    if "resume" in args:  # the run's own config.json, not in a fresh clone
        return set()
    values = dict(PRESETS[args.pop("preset")]) if "preset" in args else {}
    config = TrainConfig(**(values | args))
    config.validate()
    return {(config.env_id, config.effective_heuristics, config.algo)}


def _sweep_pairs(rest: str) -> set[tuple[str, str, str]]:
    """The same for ``ebeac-sweep REST``: its flags, its sweep file and every trial of its grid, validated as
    ``ebeac-sweep`` does before Ray starts (not the run folders already there, which a fresh clone lacks)."""
    from ebeac.run.sweep_cli import build_parser, build_spec, check_max_trials
    from ebeac.run.sweep_grid import grid

    args = _parse(build_parser(), shlex.split(rest))
    trials = grid(build_spec(args))
    check_max_trials(args.max_trials)  # ebeac-sweep's own check, before Ray starts
    return {(c.env_id, c.effective_heuristics, c.algo) for _, c in trials}


def value_problems(found: list[tuple[str, str, str]]) -> tuple[list[str], int]:
    """One line per ``ebeac-train``/``ebeac-sweep`` command whose values its program would refuse (a flag's type
    or choice, a preset, a sweep file, a config field, an env id, a heuristic set, an env with no layout for it),
    and how many commands were checked. Commands with a placeholder, ``--help``, or a program's output line
    (``ebeac-train: ...``) are not commands to run as shown, and are left out."""
    from ebeac.algos import registry
    from ebeac.rollout.envs import EnvSpecError, check_env_pair

    out, checked, pairs = [], 0, {}
    for where, program, shown in found:
        for rest in expand_choices(shown):
            if program not in ("ebeac-train", "ebeac-sweep") or _PLACEHOLDER.search(rest) or "--help" in rest:
                continue
            if rest.startswith(":"):
                continue
            checked += 1
            try:
                new = (_train_pairs if program == "ebeac-train" else _sweep_pairs)(rest)
            except (ValueError, TypeError, OSError) as exc:
                out.append(f"{where}: `{program}{rest.rstrip()}`: {exc}")
                continue
            for pair in new:
                pairs.setdefault(pair, f"{where}: `{program}{rest.rstrip()}`")
    for (env_id, hset, algo), where in sorted(pairs.items()):
        try:
            check_env_pair(env_id, hset, algo, registry.get(algo).needs_z)
        except EnvSpecError as exc:
            out.append(f"{where}: {exc}")
    return out, checked


def test_readme_and_results_commands_give_values_their_programs_accept(monkeypatch):
    """Every ``ebeac-train`` and ``ebeac-sweep`` command the two files show, parsed by the program's own parser and
    checked as the program checks it before training: a renamed preset, algo or env, a heuristic set that no longer
    parses, or a sweep file gone fails here."""
    monkeypatch.chdir(ROOT)  # sweep files are named relative to the checkout
    found = [c for name in DOCS for c in readme_commands((ROOT / name).read_text(), name)]
    bad, checked = value_problems(found)
    assert not bad, "\n".join(bad)
    assert checked >= 15


def test_the_value_check_catches_bad_values(monkeypatch):
    """Not vacuous: each kind of bad value is refused, with the program's reason, and the placeholders, ``--help``
    and output lines are left out."""
    monkeypatch.chdir(ROOT)
    made_up = readme_commands(
        "```bash\nebeac-train --algo sacc\nebeac-train --preset fastest\nebeac-train --total-steps 1e5\n"
        "ebeac-train --algo ebeac --heuristics distanse\nebeac-train --env drake_env/NoSuchTask-v9\n"
        "ebeac-sweep sweeps/no-such.yaml\nebeac-sweep sweeps/paper.yaml --set total_steps=-1\n"
        "ebeac-sweep --algos sac --seeds 0,x\nebeac-train --algo {sac,ebeac} --epsilon 0.1\nebeac-sweep <spec.yaml>\n"
        "ebeac-train --resume RUN_DIR\nebeac-train --help\nebeac-sweep --algos sac --max-trials 0\n```\n"
        "It prints `ebeac-train: interrupted`."
    )
    bad, checked = value_problems(made_up)
    assert checked == 11, made_up  # the choice is two commands; the slots, --help and the output line none
    expected = [
        ("line 2", "invalid choice: 'sacc'"),
        ("line 3", "invalid choice: 'fastest'"),
        ("line 4", "invalid int value: '1e5'"),
        ("line 7", "no-such.yaml"),
        ("line 8", "total_steps must be >= 1"),
        ("line 9", "--seeds takes a comma-separated list of ints"),
        ("line 5", "distanse"),
        ("line 6", "NoSuchTask-v9"),
        ("line 10", "epsilon applies to the EBE-AC algos only"),  # --algo sac --epsilon 0.1; ebeac's is fine
        ("line 14", "--max-trials must be >= 1, got 0"),
    ]
    assert len(bad) == len(expected), "\n".join(bad)
    for where, reason in expected:
        assert any(line.startswith(f"README.md {where}: ") and reason in line for line in bad), (where, reason, bad)
