"""A study's journal: every finished sample appended to one JSON-lines file as it arrives.

A Monte Carlo study that writes a journal keeps its work when it is stopped (a killed
process, a lost scheduler, Ctrl-C): :func:`auvctl.montecarlo.run_montecarlo` with
``resume=True`` reads the samples already in the journal and runs only the others. Because
each sample's draws depend only on (seed, sample), a resumed study gives the same result as
an uninterrupted one.

Format (``auvctl-montecarlo-journal``, version 1), UTF-8, one JSON object per line:

* line 1, the header: ``format``, ``version``, ``fingerprint`` (SHA-256 of the study's
  identity), ``study`` (that identity: scenario, laws, learning, start-up blend, seed,
  evaluation path, auvctl version) and ``created``;
* every further line, one finished sample: ``draws``, ``results`` (per column: totals, per
  axis MAE/MSE, bounds violated, error, divergence verdict), ``span``, ``startup_blend``.

Each line is flushed and synced before the next sample counts as done. A last line cut
short by a kill is ignored (and dropped when the journal is resumed); a sample met twice
counts once (the first). Floats keep every bit (JSON numbers, ``Infinity``/``NaN``).
"""

from __future__ import annotations

import datetime as _dt
import hashlib
import json
import os
from pathlib import Path

import numpy as np

from .errors import FieldError

__all__ = ["FORMAT", "VERSION", "Journal", "fingerprint", "read_journal"]

FORMAT = "auvctl-montecarlo-journal"
VERSION = 1


def _plain(obj):
    """numpy scalars and arrays as Python numbers and lists (json's ``default``)."""
    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    raise TypeError(f"{type(obj).__name__} is not JSON-serialisable")


def _dumps(obj) -> str:
    return json.dumps(obj, default=_plain, sort_keys=True, separators=(",", ":"))


def fingerprint(study: dict) -> str:
    """SHA-256 of a study's identity (canonical JSON: sorted keys, no spaces)."""
    return hashlib.sha256(_dumps(study).encode()).hexdigest()


def _restore(rec: dict) -> dict:
    """A sample read back as the worker made it: draws' offset, phase and span as tuples."""
    d = rec["draws"]
    rec["draws"] = {**d, "offset": tuple(d["offset"]), "phase": tuple(d["phase"])}
    rec["span"] = tuple(rec["span"])
    return rec


def read_journal(path) -> tuple[dict, dict, int]:
    """(header, {sample: record}, bytes of the valid lines) of a journal file.

    Raises :class:`~auvctl.errors.FieldError` (field ``resume``) when the file cannot be read
    or is not a journal; a damaged last line is left out, a damaged line before it is an
    error (the file was edited, not cut short).
    """
    path = Path(path)
    try:
        raw = path.read_bytes()
    except FileNotFoundError:
        raise FieldError("resume", str(path), "no study journal there (a study writes it "
                         "with --out DIR)") from None
    except OSError as exc:
        raise FieldError("resume", str(path), f"cannot be read: {exc.strerror}") from None
    lines = raw.split(b"\n")
    try:
        header = json.loads(lines[0])
    except ValueError:
        header = None
    if not isinstance(header, dict) or header.get("format") != FORMAT:
        raise FieldError("resume", str(path), f"is not an auvctl study journal (first line "
                         f"must be a {FORMAT!r} header)")
    if header.get("version") != VERSION:
        raise FieldError("resume", str(path), f"has journal version {header.get('version')!r};"
                         f" this auvctl reads version {VERSION}")
    records: dict = {}
    valid = end = len(lines[0]) + 1           # bytes up to the end of the last good line
    for k, line in enumerate(lines[1:], start=2):
        end += len(line) + 1
        if not line.strip():
            continue
        try:
            rec = _restore(json.loads(line))
            sample = int(rec["draws"]["sample"])
        except (ValueError, KeyError, TypeError):
            if k == len(lines) or (k == len(lines) - 1 and not lines[-1].strip()):
                break                  # the last line, cut short by a kill
            raise FieldError("resume", str(path), f"line {k} is damaged (not a sample "
                             "record); the journal was edited") from None
        records.setdefault(sample, rec)
        valid = min(end, len(raw))
    return header, records, valid


class Journal:
    """The journal file of one study, open for appending.

    Parameters
    ----------
    path : str or Path
        The file (its folder is created).
    study : dict
        The study's identity (:func:`fingerprint` of it goes into the header).
    resume : bool
        Read the samples already there (``records``) and append after them; the journal must
        be of the same study. Without ``resume`` (or when the file does not exist) a new
        journal replaces any old one.
    """

    def __init__(self, path, study: dict, resume: bool = False) -> None:
        self.path = Path(path)
        self.study = json.loads(_dumps(study))
        self.fingerprint = fingerprint(study)
        self.records: dict = {}
        if resume and self.path.exists():
            header, self.records, valid = read_journal(self.path)
            if header.get("fingerprint") != self.fingerprint:
                raise FieldError("resume", str(self.path), "is the journal of another study "
                                 f"({self._differences(header.get('study') or {})} differ); "
                                 "resume with the flags that started it, or start anew "
                                 "without --resume")
            with open(self.path, "r+b") as f:       # drop a last line cut short
                f.truncate(valid)
            self._file = open(self.path, "a", encoding="utf-8")
        else:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            self._file = open(self.path, "w", encoding="utf-8")
            self._write({"format": FORMAT, "version": VERSION,
                         "fingerprint": self.fingerprint, "study": self.study,
                         "created": _dt.datetime.now(_dt.timezone.utc)
                         .isoformat(timespec="seconds")})

    def _differences(self, old: dict) -> str:
        keys = sorted(k for k in set(old) | set(self.study) if old.get(k) != self.study.get(k))
        return ", ".join(keys) or "their identities"

    def _write(self, obj) -> None:
        self._file.write(_dumps(obj) + "\n")
        self._file.flush()
        os.fsync(self._file.fileno())

    def append(self, record: dict) -> None:
        """Write one finished sample (flushed and synced)."""
        self._write(record)

    def close(self) -> None:
        self._file.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc) -> None:
        self.close()
