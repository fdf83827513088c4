"""Writing a report's files: each whole or not at all, noted so that the command lines can say what they wrote."""

from __future__ import annotations

import csv
import io
from pathlib import Path

from ebeac import files

_written: list[Path] | None = None
"""The files written so far by the running ``ebeac-report`` / ``ebeac-plot`` (:func:`_main` prints them); None
outside one."""


def replace_atomically(path: Path, write) -> None:
    """:func:`ebeac.files.replace_atomically`, noting ``path`` among the files this command wrote."""
    files.replace_atomically(path, write)
    if _written is not None:
        _written.append(Path(path))


def write_text_atomically(path: Path, text: str) -> None:
    """:func:`ebeac.files.write_text_atomically`, noted likewise."""
    replace_atomically(path, lambda tmp: tmp.write_text(text, encoding="utf-8", newline=""))


def write_csv(path: Path, header: list[str], rows) -> None:
    buf = io.StringIO(newline="")
    writer = csv.writer(buf)
    writer.writerow(header)
    writer.writerows(rows)
    write_text_atomically(path, buf.getvalue())


def remove_stale(out: Path, names: tuple[str, ...]) -> None:
    """Delete outputs of an earlier report into ``out`` that this one has nothing to write for (they would be read
    as this report's)."""
    for name in names:
        (out / name).unlink(missing_ok=True)


def write_rows(rows: list[dict], out: Path, name: str) -> None:
    keys = list(rows[0])
    write_csv(out / f"{name}.csv", keys, ([r[k] for k in keys] for r in rows))


def markdown(rows: list[dict]) -> list[str]:
    keys = list(rows[0])
    return ["| " + " | ".join(keys) + " |", "|" + "---|" * len(keys)] + [
        "| " + " | ".join(str(r[k]) for k in keys) + " |" for r in rows
    ]
