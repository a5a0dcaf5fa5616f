"""Cohort manifests: which file holds which driver's trial.

A cohort is a directory with one manifest, in either form:

``manifest.json``
    Written by ``steerfeel cohort`` (or by hand): a JSON object whose
    ``files`` list holds ``{"file": str, "driver": str, "trial": int}``
    entries, and optionally ``experiment`` (the header of the experiment
    the cohort was simulated in, :meth:`steerfeel.Experiment.header`).
``manifest.csv``
    For a folder of raw simulator logs: UTF-8, the header exactly
    ``file,driver,trial``, then one row per log.

In both, file paths are relative to the manifest and must stay inside its
directory (no absolute paths, no ``..`` out of it); extra columns, a
duplicate (driver, trial), a missing file, or both manifest forms in one
directory are refused.  Every problem is one :class:`~steerfeel.DataError`
line naming the manifest and the row or entry.
"""

from __future__ import annotations

import csv
import io
import re
from dataclasses import dataclass
from pathlib import Path

from steerfeel.errors import DataError
from steerfeel.files import loads_json

__all__ = [
    "MANIFEST_JSON",
    "MANIFEST_CSV",
    "MANIFEST_HEADER",
    "DRIVER_ID",
    "ManifestEntry",
    "Manifest",
    "read_manifest",
    "has_manifest",
    "check_driver_id",
]

MANIFEST_JSON = "manifest.json"
MANIFEST_CSV = "manifest.csv"
MANIFEST_HEADER = ("file", "driver", "trial")
"""tuple of str: the header row of ``manifest.csv``, exactly."""

_TRIAL = re.compile(r"^[1-9][0-9]*$")

DRIVER_ID = re.compile(r"^[A-Za-z0-9][A-Za-z0-9._-]{0,63}$")
"""re.Pattern: a valid driver id: 1 to 64 letters, digits, '.', '_' or '-', starting with a letter or a digit
(a driver id names a results folder, so it may not hold a path separator or start with a dot)."""
_MAX_BYTES = 64 * 2**20


@dataclass(frozen=True)
class ManifestEntry:
    """One record of a cohort: ``path`` (resolved inside the directory), ``driver``, ``trial``, and
    ``where`` (the manifest row or entry, for messages)."""

    path: Path
    driver: str
    trial: int
    where: str


@dataclass(frozen=True)
class Manifest:
    """A cohort directory's manifest.

    Attributes
    ----------
    directory : pathlib.Path
    path : pathlib.Path
        The manifest file.
    kind : str
        ``"json"`` or ``"csv"``.
    entries : tuple of ManifestEntry
    experiment : dict or None
        The ``experiment`` header of a ``manifest.json`` (None otherwise).
    """

    directory: Path
    path: Path
    kind: str
    entries: tuple
    experiment: dict = None


def has_manifest(directory) -> bool:
    """Whether a directory holds a manifest (either form)."""
    d = Path(directory)
    return (d / MANIFEST_JSON).is_file() or (d / MANIFEST_CSV).is_file()


def _inside(directory: Path, name, where):
    if not isinstance(name, str) or not name.strip():
        raise DataError(f"{where}: 'file' must be a non-empty path string, got {name!r}")
    if "\x00" in name:
        raise DataError(f"{where}: 'file' holds a NUL character")
    rel = Path(name)
    if rel.is_absolute() or name.startswith(("/", "\\")) or re.match(r"^[A-Za-z]:", name):
        raise DataError(
            f"{where}: file {name!r} is an absolute path; manifest paths are relative to the manifest's directory"
        )
    root = directory.resolve()
    target = (directory / rel).resolve()
    if target != root and root not in target.parents:
        raise DataError(f"{where}: file {name!r} lies outside the manifest's directory")
    if not target.is_file():
        raise DataError(f"{where}: file {name!r} not found")
    return directory / rel


def check_driver_id(value, where):
    """Return a valid driver id (:data:`DRIVER_ID`), or raise one DataError naming ``where``."""
    if not isinstance(value, str) or not value.strip():
        raise DataError(f"{where}: 'driver' must be a non-empty string, got {value!r}")
    if not DRIVER_ID.match(value):
        raise DataError(
            f"{where}: driver id {value[:80]!r} is not valid: 1 to 64 letters, digits, '.', '_' or '-', "
            f"starting with a letter or digit (it names the driver's results folder)"
        )
    return value


_driver = check_driver_id


def _read_json(directory: Path, path: Path) -> Manifest:
    try:
        if path.stat().st_size > _MAX_BYTES:
            raise DataError(f"{path}: larger than {_MAX_BYTES // 2**20} MiB; not a manifest")
        manifest = loads_json(path.read_text(encoding="utf-8"), source=str(path), what="the manifest")
    except DataError:
        raise
    except (OSError, ValueError) as exc:
        raise DataError(f"{path}: not readable JSON ({str(exc).splitlines()[0][:80]})") from None
    entries = manifest.get("files") if isinstance(manifest, dict) else None
    if not isinstance(entries, list):
        raise DataError(f"{path}: no 'files' list of {{file, driver, trial}} entries")
    out = []
    for i, ent in enumerate(entries, start=1):
        where = f"{path}: entry {i}"
        if not (isinstance(ent, dict) and {"file", "driver", "trial"} <= set(ent)):
            raise DataError(f"{where} needs 'file', 'driver' and 'trial'")
        trial = ent["trial"]
        if isinstance(trial, bool) or not isinstance(trial, int) or trial < 1:
            raise DataError(f"{where}: 'trial' must be a positive whole number, got {trial!r}")
        out.append(ManifestEntry(_inside(directory, ent["file"], where), _driver(ent["driver"], where), trial, where))
    head = manifest.get("experiment")
    if head is not None and not isinstance(head, dict):
        raise DataError(f"{path}: 'experiment' must be an object (name, hash, toml)")
    return Manifest(directory, path, "json", _unique(out, path), head)


def _read_csv(directory: Path, path: Path) -> Manifest:
    try:
        if path.stat().st_size > _MAX_BYTES:
            raise DataError(f"{path}: larger than {_MAX_BYTES // 2**20} MiB; not a manifest")
        text = path.read_text(encoding="utf-8-sig")
    except DataError:
        raise
    except UnicodeDecodeError:
        raise DataError(f"{path}: not a UTF-8 text file") from None
    except OSError as exc:
        raise DataError(f"{path}: cannot read ({exc.strerror or type(exc).__name__})") from None
    rows = list(csv.reader(io.StringIO(text)))
    if not rows:
        raise DataError(f"{path}: empty; the first line must be {','.join(MANIFEST_HEADER)}")
    header = [c.strip() for c in rows[0]]
    if tuple(header) != MANIFEST_HEADER:
        raise DataError(
            f"{path}: line 1: the header must be exactly {','.join(MANIFEST_HEADER)}, got {','.join(header)[:80]!r}"
        )
    out = []
    for k, row in enumerate(rows[1:], start=2):
        where = f"{path}: line {k}"
        if not row or all(not c.strip() for c in row):
            continue
        if len(row) != 3:
            raise DataError(f"{where}: {len(row)} values, expected 3 ({','.join(MANIFEST_HEADER)})")
        name, driver, trial = (c.strip() for c in row)
        if not _TRIAL.match(trial):
            raise DataError(f"{where}: trial {trial[:20]!r} is not a positive whole number")
        out.append(ManifestEntry(_inside(directory, name, where), _driver(driver, where), int(trial), where))
    if not out:
        raise DataError(f"{path}: no rows after the header")
    return Manifest(directory, path, "csv", _unique(out, path), None)


def _unique(entries, path):
    seen = {}
    for e in entries:
        key = (e.driver, e.trial)
        if key in seen:
            raise DataError(
                f"{e.where}: driver {e.driver} trial {e.trial} is listed twice (first at "
                f"{seen[key].rsplit(': ', 1)[-1]})"
            )
        seen[key] = e.where
    return tuple(entries)


def read_manifest(directory) -> Manifest:
    """Read and check the manifest of a cohort directory (either form; see the module docstring).

    Raises
    ------
    DataError
        No manifest, both forms, or a bad row or entry (one line naming the
        manifest and the row).
    """
    directory = Path(directory)
    js, cs = directory / MANIFEST_JSON, directory / MANIFEST_CSV
    if js.exists() and cs.exists():
        raise DataError(f"{directory}: holds both {MANIFEST_JSON} and {MANIFEST_CSV}; keep one")
    if js.is_file():
        return _read_json(directory, js)
    if cs.is_file():
        return _read_csv(directory, cs)
    raise DataError(
        f"{directory}: no {MANIFEST_JSON} or {MANIFEST_CSV} (a cohort directory needs one; or pass the trial files)"
    )
