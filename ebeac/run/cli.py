"""``ebeac-train``: the command line, generated from :class:`ebeac.config.TrainConfig` (help = field docstrings).

Every flag defaults to "not given" so that ``--preset`` values, per-algorithm defaults (ε = 0.2 for ebeac-diayn)
and ``--resume`` (which takes the run's ``config.json``) are only overridden by what the user actually typed.
"""

from __future__ import annotations

import argparse
import ast
import dataclasses
import inspect
import logging
import re
import sys
import types
from collections.abc import Sequence
from typing import Any, Union, get_args, get_origin, get_type_hints

from ebeac.config import ALGOS, PRESETS, TrainConfig
from ebeac.errors import OneLineParser

FLAG_NAMES: dict[str, list[str]] = {
    "env_id": ["--env", "--env-id"],
    "diayn_lambda": ["--lambda", "--diayn-lambda"],
    "skills": ["--skills", "-K"],
}
"""Flags that differ from ``--field-name``."""
SKIPPED = {"extra"}


def field_docs(cls: type) -> dict[str, str]:
    """Docstrings written under dataclass fields (``x: int = 1`` followed by a string literal)."""
    tree = ast.parse(inspect.getsource(cls))
    body = tree.body[0].body  # type: ignore[attr-defined]
    docs: dict[str, str] = {}
    for node, nxt in zip(body, body[1:], strict=False):
        if isinstance(node, ast.AnnAssign) and isinstance(node.target, ast.Name):
            if isinstance(nxt, ast.Expr) and isinstance(nxt.value, ast.Constant) and isinstance(nxt.value.value, str):
                docs[node.target.id] = " ".join(nxt.value.value.split())
    return docs


_ROLE = re.compile(r":[a-z]+(?::[a-z]+)?:`(~?)([^`<]*?)\s*(?:<([^`>]*)>)?`")
_LITERAL = re.compile(r"``(.+?)``")


def plain_text(rst: str) -> str:
    """Docstring reST as plain text for ``--help``: literals lose their double backticks, a cross-reference role
    becomes the name it refers to (its last part with ``~``; its title when it has one)."""

    def role(m: re.Match[str]) -> str:
        tilde, title, target = m.groups()
        if target is not None and title:  # :role:`title <target>`
            return title
        name = target if target is not None else title
        return name.rsplit(".", 1)[-1] if tilde else name

    return _LITERAL.sub(r"\1", _ROLE.sub(role, rst))


def preset_help() -> str:
    """``--preset`` help: each preset of :data:`ebeac.config.PRESETS` and the fields it sets."""
    listed = "; ".join(
        f"{name}: " + ", ".join(f"{key}={value}" for key, value in values.items()) for name, values in PRESETS.items()
    )
    return f"named defaults (flags given on the command line still win): {listed}"


def _base_type(hint: Any) -> Any:
    if get_origin(hint) in (Union, types.UnionType):
        args = [a for a in get_args(hint) if a is not type(None)]
        return args[0]
    return hint


def build_parser() -> argparse.ArgumentParser:
    parser = OneLineParser(prog="ebeac-train", description="Train SAC, EBE-AC, DIAYN, EBE-AC + DIAYN or CrossQ.")
    parser.add_argument(
        "--resume",
        metavar="RUN_DIR",
        default=argparse.SUPPRESS,
        help="continue a run from its last checkpoint (exactly, unless that checkpoint was written on Ctrl-C/SIGTERM "
        "mid-segment: then the episode running at that step was cut)",
    )
    parser.add_argument(
        "--preset",
        choices=sorted(PRESETS),
        default=argparse.SUPPRESS,
        help=preset_help().replace("%", "%%"),
    )
    docs, hints = field_docs(TrainConfig), get_type_hints(TrainConfig)
    for f in dataclasses.fields(TrainConfig):
        if f.name in SKIPPED:
            continue
        flags = FLAG_NAMES.get(f.name, ["--" + f.name.replace("_", "-")])
        kind = _base_type(hints[f.name])
        default = f.default
        help_text = f"{plain_text(docs.get(f.name, ''))} (default: {default})".replace("%", "%%")
        kwargs: dict[str, Any] = {"dest": f.name, "default": argparse.SUPPRESS, "help": help_text}
        if kind is bool:
            kwargs["action"] = argparse.BooleanOptionalAction
        else:
            kwargs["type"] = kind
            kwargs["metavar"] = f.name.upper()
        if f.name == "algo":
            kwargs["choices"] = ALGOS
        parser.add_argument(*flags, **kwargs)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``ebeac-train``; returns the exit status (2 for a user's mistake)."""
    from ebeac.errors import UserInputError
    from ebeac.interrupt import Interrupted
    from ebeac.rollout.envs import EnvSpecError
    from ebeac.run.trainer import NonFiniteLossError, Trainer

    args = vars(build_parser().parse_args(argv))
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(levelname)s %(name)s: %(message)s")
    resume = args.pop("resume", None)
    preset = args.pop("preset", None)
    try:
        if resume is not None:
            if preset is not None:
                raise UserInputError("--preset cannot be combined with --resume (the run's config.json is used)")
            trainer = Trainer.resume(resume, overrides=args)
        else:
            values: dict[str, Any] = dict(PRESETS[preset]) if preset else {}
            values.update(args)
            trainer = Trainer(TrainConfig(**values))
    except (UserInputError, EnvSpecError) as exc:
        print(f"ebeac-train: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:  # Ctrl-C while the envs and learner were being built: nothing was trained
        print("ebeac-train: interrupted before training started", file=sys.stderr)
        return 130
    from tqdm.contrib.logging import logging_redirect_tqdm

    try:
        with trainer.stop:  # entered before "run dir:" is printed: a signal after that line is a stop request
            print(f"run dir: {trainer.run_dir}", flush=True)
            with logging_redirect_tqdm():
                row = trainer.train()
    except NonFiniteLossError as exc:
        print(f"ebeac-train: error: {exc}", file=sys.stderr)
        return 1
    except Interrupted as exc:
        print(exc, file=sys.stderr)
        return exc.exit_status
    except KeyboardInterrupt as exc:  # a second signal before the checkpoint was written
        from ebeac.checkpoint import STATE_FILE

        if (trainer.run_dir / "checkpoints" / STATE_FILE).exists():
            then = f"resume from the last checkpoint with: ebeac-train --resume {trainer.run_dir}"
        else:
            then = f"no checkpoint was written yet: run it again (with another --run-dir than {trainer.run_dir})"
        print(f"ebeac-train: stopped at once; {then}", file=sys.stderr)
        return 128 + int(getattr(exc, "signum", 2))  # 130 for SIGINT, 143 for SIGTERM
    if row:
        print(
            f"done: env_steps={row['env_steps']} headline success={row.get('eval_headline_success', float('nan')):.2f} "
            f"return={row.get('eval_headline_return', float('nan')):.2f}  ({trainer.run_dir})"
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
