"""The errors a user's mistake raises: the command lines print the message on one line and exit with status 2."""

from __future__ import annotations

import argparse
from typing import NoReturn


class UserInputError(ValueError):
    """A user's mistake: the CLI prints the message on one line and exits with status 2."""


class CheckpointError(UserInputError):
    """A checkpoint that is missing, corrupt, or from another env / heuristic set / algorithm."""


class OneLineParser(argparse.ArgumentParser):
    """An ``ArgumentParser`` whose errors are one line on stderr, exit status 2 (argparse prints its usage too)."""

    def error(self, message: str) -> NoReturn:
        self.exit(2, f"{self.prog}: error: {message}\n")
