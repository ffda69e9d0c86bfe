"""The episodes file ``DIR/episodes.jsonl``: an experiment's only state, and its report's input.

A header line (the spec and a fingerprint of what defines the episodes), then one fsync'd line
per finished episode, then one line per session (engine, workers, wall time).  A crash can
leave at most a partial last line, which :func:`read_episodes` detects and drops.
:mod:`lab.experiment` writes it, :mod:`lab.report` reads it.
"""

from __future__ import annotations

import json
import os
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from runtime.errors import InputError
from runtime.trace import canonical_json

EPISODES_FILE = "episodes.jsonl"
FORMAT = 1  # version of the episodes file


@dataclass
class EpisodesFile:
    """What ``episodes.jsonl`` holds: its header, finished episodes (first of any duplicate) and sessions."""

    path: Path
    header: dict[str, Any]
    episodes: list[dict[str, Any]]
    sessions: list[dict[str, Any]]
    dropped_partial: bool = False  # a partial last line (a crash while writing) was found
    duplicates: int = 0

    def done(self) -> set[tuple[str, int]]:
        return {(e["condition"], e["seed"]) for e in self.episodes}


def read_episodes(path: str | os.PathLike[str]) -> EpisodesFile:
    """Read an episodes file; a partial last line is dropped (``dropped_partial``), any other
    damage raises :class:`InputError` naming the line."""
    path = Path(path)
    try:
        data = path.read_bytes()
    except FileNotFoundError:
        raise InputError(f"{path}: no such file (an experiment's output folder holds {EPISODES_FILE})") from None
    except OSError as exc:
        raise InputError(f"{path}: cannot read ({exc.__class__.__name__})") from None
    lines = data.split(b"\n")
    partial = lines.pop() != b""  # the text after the last newline: empty unless a write was cut
    records = []
    for number, line in enumerate(lines, 1):
        try:
            record = json.loads(line)
        except (ValueError, UnicodeDecodeError):
            raise InputError(f"{path} line {number}: not a JSON object (the file is damaged)") from None
        if not isinstance(record, dict) or record.get("type") not in ("header", "episode", "session"):
            raise InputError(f"{path} line {number}: expected a header, episode or session record")
        records.append((number, record))
    if not records or records[0][1]["type"] != "header":
        raise InputError(f"{path}: line 1 is not the header of a schemabot experiment")
    header = records[0][1]
    if header.get("format") != FORMAT:
        raise InputError(f"{path}: episodes file format {header.get('format')!r}, this schemabot reads {FORMAT}")
    episodes, sessions, seen, duplicates = [], [], set(), 0
    for number, record in records[1:]:
        if record["type"] == "header":
            raise InputError(f"{path} line {number}: a second header (two experiments in one file?)")
        if record["type"] == "session":
            sessions.append(record)
            continue
        if (
            not isinstance(record.get("condition"), str)
            or not isinstance(record.get("seed"), int)
            or not isinstance(record.get("figures"), dict)
        ):
            raise InputError(f"{path} line {number}: an episode record needs condition, seed and figures")
        key = (record["condition"], record["seed"])
        if key in seen:
            duplicates += 1
            continue
        seen.add(key)
        episodes.append(record)
    return EpisodesFile(path, header, episodes, sessions, partial, duplicates)


class EpisodeAppender:
    """Appends records to an episodes file, one fsync'd ``write`` per line.

    A line is written by a single ``os.write`` of the whole line and its newline on an
    ``O_APPEND`` descriptor, then fsynced: after a crash the file ends either with a whole
    line or with part of the last one, which :func:`read_episodes` drops.
    """

    def __init__(self, path: Path) -> None:
        self.path = path
        self._fd = os.open(path, os.O_WRONLY | os.O_APPEND)

    def append(self, record: Mapping[str, Any]) -> None:
        line = (canonical_json(record) + "\n").encode("utf-8")
        view = memoryview(line)
        while view:
            written = os.write(self._fd, view)
            view = view[written:]
        os.fsync(self._fd)

    def close(self) -> None:
        if self._fd >= 0:
            os.close(self._fd)
            self._fd = -1
