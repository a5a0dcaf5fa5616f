"""The toolkit's file plumbing: atomic writes, JSON, CSV, locks and atomic output directories.

The one home of the helpers every writer of steerfeel and ``identification``
uses, so that each piece of plumbing exists once:

* atomic files: :func:`atomic_open` (temporary file beside the target, fsync,
  :func:`os.replace`), :func:`atomic_write_text`, :func:`atomic_write_bytes`,
  :func:`atomic_write_json`; :data:`TMP_PATTERN` names the temporary files and
  :func:`remove_temporary_files` clears those a killed run left;
* JSON: :func:`json_default` (the ``default=`` hook for numpy scalars, arrays
  and tuples), :func:`to_jsonable` (the same as plain Python values, with a
  policy for NaN and infinity), :func:`dumps_json` (the text
  :func:`atomic_write_json` writes) and :func:`loads_json` (reading, with a
  nesting limit :data:`JSON_MAX_DEPTH`);
* CSV: :func:`format_csv_value`, :func:`csv_text` and :func:`write_csv`, which
  write every float as ``repr(float(v))`` (the shortest text that reads back
  to the same double, never the repr of a numpy scalar);
* locks: :data:`LOCK_NAME`, :func:`check_lock`, :func:`output_lock`;
* output files and directories: :func:`check_output_file`,
  :func:`check_output_directory` and :func:`atomic_directory` (build in a
  temporary sibling, swap into place; a directory is replaced only when its
  marker, :data:`MARKER_KINDS`, and inventory say steerfeel made it).

Every problem is a one-line :class:`~steerfeel.errors.DataError`,
:class:`~steerfeel.errors.ParameterError` or
:class:`~steerfeel.errors.SteerfeelError` naming the file.
"""

from __future__ import annotations

import csv
import io
import json
import math
import os
import pathlib
import re
import shutil
import uuid
import warnings
from contextlib import contextmanager
from pathlib import Path

import numpy as np

from steerfeel.errors import CleanupWarning, DataError, ParameterError, SteerfeelError

__all__ = [
    "make_output_directory",
    "TMP_PATTERN",
    "LOCK_NAME",
    "JSON_MAX_DEPTH",
    "MARKER_KINDS",
    "DEFAULT_MARKER",
    "display_path",
    "shorten",
    "os_reason",
    "json_default",
    "to_jsonable",
    "dumps_json",
    "loads_json",
    "atomic_open",
    "atomic_write_text",
    "atomic_write_bytes",
    "atomic_write_json",
    "format_csv_value",
    "csv_text",
    "write_csv",
    "check_output_file",
    "check_lock",
    "output_lock",
    "remove_temporary_files",
    "check_output_directory",
    "atomic_directory",
]


# ----------------------------------------------------------------------------
# messages
# ----------------------------------------------------------------------------


def display_path(path) -> str:
    """The path as given, as a str for messages.

    Parameters
    ----------
    path : str or os.PathLike or object
        A path (anything else is shown with :func:`str`).

    Returns
    -------
    str
    """
    try:
        return os.fspath(path)
    except TypeError:
        return str(path)


def shorten(text, limit: int = 60) -> str:
    """Text on one line, cut to ``limit`` characters (ending ``...``) for a one-line message.

    Parameters
    ----------
    text : object
        Shown with :func:`str`.
    limit : int
        Largest length [characters].

    Returns
    -------
    str
    """
    text = str(text).replace("\n", " ").replace("\r", " ")
    return text if len(text) <= limit else text[: limit - 3] + "..."


def os_reason(exc: OSError) -> str:
    """The reason of an :class:`OSError` for a message (its ``strerror``, else the exception's type name)."""
    return exc.strerror or type(exc).__name__


_src = display_path
_short = shorten


# ----------------------------------------------------------------------------
# JSON
# ----------------------------------------------------------------------------


def json_default(value):
    """The ``default=`` hook of :func:`json.dumps` for steerfeel's values.

    numpy integers, floats and bools become Python ``int``, ``float`` and
    ``bool``; arrays become (nested) lists; tuples become lists.

    Parameters
    ----------
    value : object
        A value :mod:`json` cannot serialise itself.

    Returns
    -------
    int, float, bool or list

    Raises
    ------
    TypeError
        Any other type.
    """
    if isinstance(value, np.integer):
        return int(value)
    if isinstance(value, np.floating):
        return float(value)
    if isinstance(value, np.bool_):
        return bool(value)
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, tuple):
        return list(value)
    raise TypeError(f"value of type {type(value).__name__} is not JSON serialisable")


def to_jsonable(obj, *, nonfinite: str = "keep"):
    """A copy of ``obj`` made of plain Python values that :mod:`json` writes.

    Dicts become dicts with ``str`` keys, lists, tuples and numpy arrays
    become lists, numpy bools, integers and floats become ``bool``, ``int``
    and ``float``; anything else is kept as it is.

    Parameters
    ----------
    obj : object
        The value (nested dicts, lists, tuples, arrays, scalars).
    nonfinite : {"keep", "null"}
        NaN and infinity: kept as floats (``"keep"``; JSON ``NaN`` /
        ``Infinity`` with ``allow_nan=True``) or written as ``None``
        (``"null"``, strict JSON).

    Returns
    -------
    object
    """
    if nonfinite not in ("keep", "null"):
        raise ValueError(f"nonfinite must be 'keep' or 'null', got {nonfinite!r}")
    return _jsonable(obj, nonfinite == "null")


def _jsonable(x, null):
    if isinstance(x, dict):
        return {str(k): _jsonable(v, null) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_jsonable(v, null) for v in x]
    if isinstance(x, np.ndarray):
        return _jsonable(x.tolist(), null)
    if isinstance(x, (bool, np.bool_)):
        return bool(x)
    if isinstance(x, np.integer):
        return int(x)
    if isinstance(x, (float, np.floating)):
        return None if null and not math.isfinite(x) else float(x)
    return x


def dumps_json(data, *, indent: int | None = 1, sort_keys: bool = True, allow_nan: bool = True) -> str:
    """The JSON text steerfeel writes: numpy values through :func:`json_default`, ASCII only.

    Parameters
    ----------
    data : object
        The value.
    indent : int or None
        Indentation [spaces]; None: one line.
    sort_keys : bool
        Sort the keys of objects.
    allow_nan : bool
        Write NaN and infinity as ``NaN`` / ``Infinity`` (which Python reads
        back); False refuses them (strict JSON).

    Returns
    -------
    str
        The text, without a final newline.

    Raises
    ------
    TypeError, ValueError
        A value is not serialisable, or is not finite with ``allow_nan=False``.
    """
    return json.dumps(data, indent=indent, sort_keys=sort_keys, allow_nan=allow_nan, default=json_default)


JSON_MAX_DEPTH = 64
"""int: deepest nesting of arrays and objects accepted in a JSON text read by steerfeel (manifests,
metadata, checkpoints)."""


def loads_json(text, *, source="<json>", what="JSON"):
    """Parse JSON, refusing nesting deeper than :data:`JSON_MAX_DEPTH` (one-line DataError, never a
    RecursionError).

    Parameters
    ----------
    text : str
    source : str
        The file, for the message.
    what : str
        What the text is (``"metadata 'units'"``...), for the message.
    """
    depth = 0
    in_string = escaped = False
    for ch in text:
        if in_string:
            if escaped:
                escaped = False
            elif ch == "\\":
                escaped = True
            elif ch == '"':
                in_string = False
        elif ch == '"':
            in_string = True
        elif ch in "[{":
            depth += 1
            if depth > JSON_MAX_DEPTH:
                raise DataError(f"{source}: {what} is nested deeper than {JSON_MAX_DEPTH} levels")
        elif ch in "]}":
            depth -= 1
    try:
        return json.loads(text)
    except RecursionError:  # pragma: no cover - the scan above refuses such depths first
        raise DataError(f"{source}: {what} is nested too deeply") from None


# ----------------------------------------------------------------------------
# atomic writing
# ----------------------------------------------------------------------------


TMP_PATTERN = re.compile(r"^\..+\.[0-9a-f]{12}\.tmp$")
"""re.Pattern: names of the temporary files of :func:`atomic_open` (``.NAME.<12 hex>.tmp``), for the
clean-up of a killed run's leftovers."""


@contextmanager
def atomic_open(path, *, binary: bool = False):
    """Open a temporary file beside ``path``; move it into place when the block ends without an error.

    The one atomic-write helper of the toolkit: the temporary file is
    ``.NAME.<12 hex>.tmp`` in the target's directory (:data:`TMP_PATTERN`),
    created with mode ``0o666`` less the umask (every file steerfeel writes
    has the same mode), flushed and fsynced, then renamed over ``path`` with
    :func:`os.replace`.  On an error it is removed and ``path`` is left as it
    was.

    Yields
    ------
    file
        Text (UTF-8, ``\n`` newlines) or binary file object.

    Raises
    ------
    DataError
        The file cannot be written (one line naming it).
    """
    src = _src(path)
    directory = os.path.dirname(os.path.abspath(src))
    tmp = os.path.join(directory, f".{os.path.basename(src)}.{uuid.uuid4().hex[:12]}.tmp")
    flags = os.O_WRONLY | os.O_CREAT | os.O_EXCL | getattr(os, "O_BINARY", 0)
    try:
        fd = os.open(tmp, flags, 0o666)
    except FileNotFoundError as exc:
        raise DataError(f"{src}: cannot write file (directory {directory!r} does not exist)") from exc
    except OSError as exc:
        raise DataError(f"{src}: cannot write file ({os_reason(exc)})") from exc
    try:
        if binary:
            fh = os.fdopen(fd, "wb")
        else:
            fh = os.fdopen(fd, "w", encoding="utf-8", newline="\n")
        with fh:
            yield fh
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, src)
    except BaseException as exc:
        try:
            os.unlink(tmp)
        except OSError:
            pass
        if isinstance(exc, OSError):
            raise DataError(f"{src}: cannot write file ({os_reason(exc)})") from exc
        raise


def atomic_write_text(path, text: str) -> None:
    """Write UTF-8 text to ``path`` atomically (:func:`atomic_open`).

    Raises
    ------
    DataError
        The file cannot be written (nothing is left behind).
    """
    with atomic_open(path) as fh:
        fh.write(text)


def atomic_write_bytes(path, data: bytes) -> None:
    """Write bytes to ``path`` atomically (:func:`atomic_open`).

    Raises
    ------
    DataError
        The file cannot be written (nothing is left behind).
    """
    with atomic_open(path, binary=True) as fh:
        fh.write(data)


def atomic_write_json(path, data, *, allow_nan: bool = True, indent: int = 1, parents: bool = False) -> None:
    """Write JSON atomically (:func:`atomic_open`): the text of :func:`dumps_json` and a newline.

    numpy scalars and arrays are written as numbers and lists, keys sorted.
    ``allow_nan=False`` refuses NaN and infinity (strict JSON); with the
    default they are written as ``NaN`` / ``Infinity``, which Python reads
    back.

    Parameters
    ----------
    path : str or os.PathLike
        The file.
    data : object
        The value.
    allow_nan : bool
        See :func:`dumps_json`.
    indent : int
        Indentation [spaces].
    parents : bool
        Create the file's directory (and its parents) first.

    Raises
    ------
    DataError
        The file cannot be written, or the data is not JSON-serialisable.
    """
    try:
        text = dumps_json(data, indent=indent, allow_nan=allow_nan)
    except (TypeError, ValueError) as exc:
        raise DataError(f"{_src(path)}: cannot be written as JSON ({_short(exc)})") from None
    if parents:
        Path(path).parent.mkdir(parents=True, exist_ok=True)
    atomic_write_text(path, text + "\n")


# ----------------------------------------------------------------------------
# CSV
# ----------------------------------------------------------------------------


def format_csv_value(value, *, nonfinite: str | None = None) -> str:
    """One CSV cell: floats (and numpy floats) as ``repr(float(v))``, round-trip exact.

    ``None`` is the empty cell; bools (also numpy's) are ``True`` /
    ``False``; integers (also numpy's) are decimal; anything else is
    :func:`str`.  The repr of a numpy scalar (``np.float64(0.1)``) is never
    written.

    Parameters
    ----------
    value : object
    nonfinite : str, optional
        The cell of a NaN or infinite float (``""``: empty); default its
        repr (``nan``, ``inf``, ``-inf``).

    Returns
    -------
    str
    """
    if value is None:
        return ""
    if isinstance(value, (bool, np.bool_)):
        return str(bool(value))
    if isinstance(value, (float, np.floating)):
        value = float(value)
        if nonfinite is not None and not math.isfinite(value):
            return nonfinite
        return repr(value)
    if isinstance(value, np.integer):
        return str(int(value))
    return str(value)


def csv_text(header, rows, *, nonfinite: str | None = None) -> str:
    """The CSV text of a table: a header row, then one row per sequence, cells by :func:`format_csv_value`.

    Quoting is :mod:`csv`'s (only cells holding a comma, quote or line break
    are quoted); lines end with ``\\n``.

    Parameters
    ----------
    header : sequence of str
        Column names.
    rows : iterable of sequence
        The cells of each row.
    nonfinite : str, optional
        See :func:`format_csv_value`.

    Returns
    -------
    str
    """
    buf = io.StringIO()
    writer = csv.writer(buf, lineterminator="\n")
    writer.writerow(list(header))
    for row in rows:
        writer.writerow([format_csv_value(v, nonfinite=nonfinite) for v in row])
    return buf.getvalue()


def write_csv(path, header, rows, *, nonfinite: str | None = None) -> None:
    """Write the :func:`csv_text` of a table to ``path`` atomically (:func:`atomic_write_text`).

    Raises
    ------
    DataError
        The file cannot be written (nothing is left behind).
    """
    atomic_write_text(path, csv_text(header, rows, nonfinite=nonfinite))


def check_output_file(path, *, overwrite: bool = False, inputs=(), option: str = "--out") -> None:
    """Refuse a single output file that would replace an input of the command, or any file without overwrite.

    Parameters
    ----------
    path : str or os.PathLike
        The output file.
    overwrite : bool
        Allow replacing an existing file (never an input).
    inputs : iterable of path
        The files the command reads.
    option : str
        The option that names ``path``, for the message.

    Raises
    ------
    ParameterError
        One line naming the option and the file.
    """
    src = _src(path)
    if os.path.isdir(src):
        raise ParameterError(f"{option} {src}: is a directory, not a file")
    parent = os.path.dirname(os.path.abspath(src))
    if not os.path.isdir(parent):
        raise ParameterError(f"{option} {src}: directory {os.path.dirname(src) or parent!r} does not exist")
    exists = os.path.lexists(src)
    target = os.path.realpath(src)
    for inp in inputs:
        inp = _src(inp)
        if os.path.realpath(inp) == target:
            raise ParameterError(f"{option} {src}: is an input of this command ({inp}); choose another file")
    if exists and not overwrite:
        raise ParameterError(f"{option} {src}: exists (add --overwrite to replace it)")


LOCK_NAME = ".steerfeel.lock"
"""str: the lock file a run holds inside an output directory it writes in place (``fit``, ``sensitivity``,
``lanechange study``)."""


def _process_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def check_lock(path, *, what: str):
    """Refuse when a live process holds the lock file ``path``; return its holder's pid if it is stale, else None.

    Raises
    ------
    SteerfeelError
        A live process on this host, or any process on another host, holds it.
    """
    import socket

    path = os.fspath(path)
    try:
        with open(path, encoding="utf-8") as fh:
            holder = json.loads(fh.read() or "{}")
        pid = int(holder.get("pid"))
    except FileNotFoundError:
        return None
    except (OSError, ValueError, TypeError, AttributeError):
        return -1  # unreadable: a lock whose writer died while writing it
    if holder.get("host") == socket.gethostname() and pid == os.getpid():
        return None  # this process's own lock
    if holder.get("host") != socket.gethostname() or _process_alive(pid):
        raise SteerfeelError(
            f"{what}: in use by steerfeel process {pid} on {holder.get('host')} (started {holder.get('started')}); "
            f"wait for it to finish, or remove {path} if that process is gone"
        )
    return pid


@contextmanager
def output_lock(path, *, what: str):
    """Hold the lock file ``path`` for the duration of a run that writes ``what``.

    The file holds this process's pid, host and start time.  A lock held by
    a live process on this host refuses the run with one line naming the
    holder (:func:`check_lock`); one left by a process that is gone (killed)
    is taken over with a :class:`~steerfeel.errors.CleanupWarning`.  A lock
    from another host is never taken over (its process cannot be checked).

    Raises
    ------
    SteerfeelError
        Another run holds the lock.
    """
    import socket
    import time

    path = os.fspath(path)
    me = {"pid": os.getpid(), "host": socket.gethostname(), "started": time.strftime("%Y-%m-%d %H:%M:%S")}
    for _ in range(3):
        try:
            fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666)
        except FileExistsError:
            stale = check_lock(path, what=what)
            try:
                os.unlink(path)
            except FileNotFoundError:
                continue
            if stale is not None:
                warnings.warn(
                    f"{what}: removed the stale lock of a run that is gone (process {stale})",
                    CleanupWarning,
                    stacklevel=3,
                )
            continue
        with os.fdopen(fd, "w", encoding="utf-8") as fh:
            fh.write(json.dumps(me))
        break
    else:  # pragma: no cover - three races in a row
        raise SteerfeelError(f"{what}: could not take the lock {path}")
    try:
        yield
    finally:
        try:
            os.unlink(path)
        except OSError:
            pass


def remove_temporary_files(directory, *, what: str) -> int:
    """Remove the temporary files of :func:`atomic_open` a killed run left below ``directory``.

    Only names of the form ``.NAME.<12 hex>.tmp`` (:data:`TMP_PATTERN`) are
    removed; the caller holds the directory's lock, so no live run is
    writing them.  Reported with a :class:`~steerfeel.errors.CleanupWarning`.

    Returns
    -------
    int
        Number of files removed.
    """
    removed = 0
    for root, _dirs, files in os.walk(directory):
        for name in files:
            if TMP_PATTERN.match(name):
                try:
                    os.unlink(os.path.join(root, name))
                    removed += 1
                except OSError:
                    pass
    if removed:
        warnings.warn(
            f"{what}: removed {removed} temporary file(s) an interrupted run left", CleanupWarning, stacklevel=2
        )
    return removed


# ----------------------------------------------------------------------------
# atomic output directory
# ----------------------------------------------------------------------------


DEFAULT_MARKER = "manifest.json"
"""str: the marker file of :func:`atomic_directory` unless told otherwise (that of a synthetic cohort)."""


def _is_empty_dir(path: Path) -> bool:
    with os.scandir(path) as it:
        return next(it, None) is None


MARKER_KINDS = {
    "manifest.json": "steerfeel synthetic cohort",
    "demo.json": "steerfeel demo",
    "report.json": "steerfeel report",
}
"""dict of str to str: the marker file steerfeel writes into each kind of output directory, and its kind."""


def _check_target(out_dir: Path, overwrite: bool, marker: str | None):
    """Refuse an output directory that must not be replaced: one steerfeel did not make, wholly.

    A non-empty directory is replaced only with ``overwrite``, and only when
    its marker is steerfeel's (JSON with the expected ``kind``) and every
    entry of the directory is in the marker's ``inventory`` (what steerfeel
    wrote there): a user's own file in it refuses the replacement by name.
    """
    if not os.path.lexists(out_dir):
        return
    if not out_dir.is_dir() or out_dir.is_symlink():
        raise SteerfeelError(f"{out_dir}: exists and is not a directory")
    if _is_empty_dir(out_dir):
        return
    if not overwrite:
        raise SteerfeelError(f"{out_dir}: directory exists and is not empty (use --overwrite to replace it)")
    if marker is None:
        raise SteerfeelError(f"{out_dir}: directory exists and is not empty; choose another --out")
    kind = MARKER_KINDS.get(marker)
    try:
        info = json.loads((out_dir / marker).read_text(encoding="utf-8"))
        if not isinstance(info, dict):
            raise ValueError
    except FileNotFoundError:
        raise SteerfeelError(
            f"{out_dir}: not a steerfeel output directory (no {marker}); refusing to replace it, choose another --out"
        ) from None
    except (OSError, ValueError, RecursionError):
        raise SteerfeelError(
            f"{out_dir}: its {marker} is not steerfeel's; refusing to replace it, choose another --out"
        ) from None
    if kind is not None and info.get("kind") != kind:
        raise SteerfeelError(
            f"{out_dir}: its {marker} is not that of a {kind} (kind {info.get('kind')!r}); refusing "
            f"to replace it, choose another --out"
        )
    inventory = info.get("inventory")
    if not isinstance(inventory, list):
        raise SteerfeelError(
            f"{out_dir}: its {marker} lists no inventory of what steerfeel wrote (an older or "
            f"hand-made directory); refusing to replace it: remove it yourself, or choose another "
            f"--out"
        )
    known = set(map(str, inventory)) | {marker}
    extra = sorted(p.name for p in out_dir.iterdir() if p.name not in known)
    if extra:
        raise SteerfeelError(
            f"{out_dir}: holds {extra[0]!r}, which steerfeel did not write there; refusing to "
            f"replace the directory, choose another --out"
        )


def check_output_directory(out_dir, *, overwrite: bool = False, marker: str | None = DEFAULT_MARKER) -> None:
    """Refuse an output directory that :func:`atomic_directory` would not replace, before any work is done.

    Parameters
    ----------
    out_dir : str or os.PathLike
        The directory.
    overwrite, marker
        As for :func:`atomic_directory`.

    Raises
    ------
    SteerfeelError
        ``out_dir`` exists and may not be replaced (one line naming why).
    """
    _check_target(Path(out_dir), overwrite, marker)


def _remove_stale(parent: Path, name: str):
    """Remove the temporary and old siblings a killed :func:`atomic_directory` of ``name`` left (reported)."""
    stale = re.compile(rf"^\.{re.escape(name)}\.[0-9a-f]{{12}}\.(tmp|old)$")
    for p in parent.iterdir() if parent.is_dir() else ():
        if stale.match(p.name) and p.is_dir() and not p.is_symlink():
            shutil.rmtree(p, ignore_errors=True)
            warnings.warn(
                f"{parent / name}: removed {p.name}, left by an interrupted run", CleanupWarning, stacklevel=3
            )


@contextmanager
def atomic_directory(out_dir, *, overwrite: bool = False, marker: str | None = DEFAULT_MARKER, also=()):
    """Build a directory in a temporary sibling and move it into place on success.

    Parameters
    ----------
    out_dir : str or os.PathLike
        Final directory.  Its parent is created if needed.
    overwrite : bool
        Replace an existing non-empty directory, only if steerfeel made it:
        its ``marker`` is steerfeel's (the kind of :data:`MARKER_KINDS`) and
        every entry in it is in the marker's inventory.  An empty directory
        is always replaced.
    marker : str or None
        The marker file the caller writes into the directory (a JSON object);
        on success its ``kind`` and ``inventory`` (the top-level entries
        written, and ``also``) are added.  None: no marker, and a non-empty
        directory is never replaced.
    also : sequence of str
        Entries the caller writes into the directory after it is in place
        (the demo's fit and report), recorded in the inventory.

    Yields
    ------
    pathlib.Path
        The temporary directory to fill.  On an exception it is removed
        and ``out_dir`` is left untouched.

    Notes
    -----
    While it builds, the run holds the lock ``.NAME.lock`` beside the
    directory (:func:`output_lock`): a second run on the same
    directory is refused, and the temporary siblings a killed run left are
    removed with a :class:`~steerfeel.errors.CleanupWarning`.

    Raises
    ------
    SteerfeelError
        ``out_dir`` exists and may not be replaced, is in use, or cannot be
        created.
    """
    out_dir = Path(out_dir)
    _check_target(out_dir, overwrite, marker)
    parent = out_dir.absolute().parent
    try:
        parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise SteerfeelError(f"{out_dir}: cannot create directory ({exc.strerror or type(exc).__name__})") from None
    with output_lock(parent / f".{out_dir.name}.lock", what=str(out_dir)):
        _remove_stale(parent, out_dir.name)
        tag = uuid.uuid4().hex[:12]
        tmp = parent / f".{out_dir.name}.{tag}.tmp"
        try:
            tmp.mkdir()
        except OSError as exc:
            raise SteerfeelError(f"{out_dir}: cannot create directory ({exc.strerror or type(exc).__name__})") from None
        try:
            yield tmp
            if marker is not None:
                path = tmp / marker
                info = json.loads(path.read_text(encoding="utf-8")) if path.is_file() else {}
                if MARKER_KINDS.get(marker):
                    info["kind"] = MARKER_KINDS[marker]
                info["inventory"] = sorted({p.name for p in tmp.iterdir()} | set(also) | {marker})
                atomic_write_text(path, json.dumps(info, indent=2) + "\n")
            _check_target(out_dir, overwrite, marker)  # it may have changed meanwhile
            old = None
            if os.path.lexists(out_dir):
                old = parent / f".{out_dir.name}.{tag}.old"
                os.replace(out_dir, old)
            try:
                os.replace(tmp, out_dir)
            except OSError:
                if old is not None:
                    os.replace(old, out_dir)
                raise
            if old is not None:
                shutil.rmtree(old, ignore_errors=True)
        except OSError as exc:
            raise SteerfeelError(f"{out_dir}: cannot write directory ({exc.strerror or type(exc).__name__})") from None
        finally:
            if tmp.exists():
                shutil.rmtree(tmp, ignore_errors=True)


def make_output_directory(path, *, option="--out"):
    """Create the output directory ``path`` and its parents (an existing one is kept).

    Parameters
    ----------
    path : str or os.PathLike
        The directory.
    option : str
        Name of ``path`` in messages.

    Raises
    ------
    SteerfeelError
        The directory cannot be created.
    """
    try:
        pathlib.Path(path).mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise SteerfeelError(
            f"{option} {path}: cannot create directory ({exc.strerror or type(exc).__name__})"
        ) from None
