"""The sweep store: a zarr group, one chunk per batch of designs, written as each batch completes.

Layout (D designs, k variables, n pose coordinates, B designs per batch):

    x                 (D, k) float64   the design values (written when the store is created)
    values/<name>     (D,)   float64   every objective and constrained value (+inf: none)
    window_lower/upper (D, n) float64  the GFNI window of each design (NaN: none)
    status            (D,)   int8      -1 pending, 0 ok, 1 infeasible, 2 failed (objectives.STATUS_NAMES)
    reason            (D,)   str       why a design is infeasible or failed ('' when ok)
    run               (D,)   int16     which run of the sweep evaluated the design (1, 2, ... on --resume)
    seconds           (D,)   float64   evaluation wall time of the design on its worker [s]

and the group attributes ``settings`` (model identity, grid, window, objectives, sampler, seed, ...),
``fingerprint`` (SHA-256 of the settings) and ``runs``. A batch is finished when its ``status`` chunk
holds no -1; ``status`` is written last, and every chunk is written atomically (zarr's LocalStore
writes a temporary file and renames it), so an interrupted run leaves every finished batch readable.

One writer at a time: :func:`acquire_lock` holds ``sweep.lock`` (written whole, then hard-linked into
place: atomic and exclusive, also on NFS; holding the pid, host and process start time, and a token
of the acquisition); a lock whose process is gone on this host is stale and taken over by exactly one
contender. On a cluster the workers write every chunk of their batches but ``status``, each only while
the lock is still the one of the run that gave it the batch; the lock holder writes ``status``.
"""

from __future__ import annotations

import contextlib
import errno
import hashlib
import json
import os
import shutil
import socket
import tempfile
from pathlib import Path

import numpy as np

from .. import __version__
from ..errors import InputError
from ..interrupts import signals_deferred
from ..outputs import MARKER, OVERWRITE_OPTION, check_directory, safe_component, show
from .objectives import OK, PENDING

FORMAT = "redkin-sweep/1"
LOCK = "sweep.lock"
KIND = "sweep"


class StoreError(InputError):
    """A store that may not be used for this sweep (another model or settings, locked, not a sweep)."""


def document_hash(model) -> str:
    """SHA-256 of the model document (its TOML text as redkin writes it): the model's identity."""
    from ..io import model_to_toml

    return hashlib.sha256(model_to_toml(model).encode("utf-8")).hexdigest()


def fingerprint(settings: dict) -> str:
    """SHA-256 of the settings that decide every stored value."""
    return hashlib.sha256(json.dumps(settings, sort_keys=True).encode("utf-8")).hexdigest()


# ---------------------------------------------------------------- the lock


def _start_time(pid: int) -> str | None:
    """The start time of process ``pid`` (clock ticks since boot, /proc), None if unknown or gone."""
    try:
        text = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return None
    return text.rsplit(")", 1)[1].split()[19]


def _alive(pid: int, started: str | None) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    now = _start_time(pid)
    return started is None or now is None or now == started  # the same pid, not a reused one


def _lock_text() -> str:
    """This process's identity, and a token of this acquisition: two runs of one process hold
    different locks (a worker's task of the first never takes the second for its own: lock_text)."""
    pid = os.getpid()
    return json.dumps({"pid": pid, "host": socket.gethostname(), "started": _start_time(pid),
                       "token": os.urandom(8).hex()})


def _write_lock(path: Path) -> None:
    """Create the lock ``path`` holding this process's identity, atomically and whole: the text is
    written to a unique temporary file first and hard-linked to ``path`` (link fails if ``path`` exists,
    also on NFS, where a lost reply is told apart by the temporary's link count, 2 once linked).
    FileExistsError when another lock is there; a reader never sees a partial lock."""
    tmp = path.with_name(f".{path.name}.{socket.gethostname()}.{os.getpid()}.{os.urandom(4).hex()}")
    fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o644)
    try:
        with os.fdopen(fd, "w") as f:
            f.write(_lock_text())
        try:
            os.link(tmp, path)
        except FileExistsError:
            if os.stat(tmp).st_nlink != 2:
                raise
    finally:
        with contextlib.suppress(FileNotFoundError):
            tmp.unlink()


#: A lock file that cannot be read as a lock (not written by this version) is judged only once it is
#: this old [s]; a lock written by :func:`_write_lock` is never partial.
UNREADABLE_LOCK_AGE = 60.0


def _read_lock(lock: Path):
    """(holder {pid, host, started} or None when unreadable, (st_dev, st_ino), age [s]) of the lock
    file, read through one descriptor; FileNotFoundError when there is none."""
    import time

    fd = os.open(lock, os.O_RDONLY)
    with os.fdopen(fd, "rb") as f:
        info = os.fstat(f.fileno())
        data = f.read(4096)
    try:
        held = json.loads(data.decode("utf-8"))
    except (UnicodeDecodeError, ValueError):
        held = None
    return (held if isinstance(held, dict) else None), (info.st_dev, info.st_ino), time.time() - info.st_mtime


def _stale(held, age: float) -> bool:
    """A lock whose process is gone on this host (or an unreadable one left long ago)."""
    if held is None:
        return age > UNREADABLE_LOCK_AGE
    pid, host = held.get("pid"), held.get("host")
    return isinstance(pid, int) and host == socket.gethostname() and not _alive(pid, held.get("started"))


def _take_over(lock: Path, identity) -> None:
    """Remove the stale lock file ``identity`` (st_dev, st_ino) if it is still the one at ``lock``.

    Only one process may remove a given stale file: the one that creates its takeover marker
    (O_EXCL, named after the file's identity). It re-reads the lock under the marker: a stale file
    is removed by nobody else (its owner is gone), so the file it judged is the file it unlinks, and
    the new lock is then created with :func:`_write_lock` like any other, which one process only wins.
    """
    marker = lock.with_name(f".{lock.name}.takeover-{identity[0]}-{identity[1]}")
    try:
        os.close(os.open(marker, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o644))
    except FileExistsError:
        return  # another process is taking this one over
    try:
        try:
            held, now, age = _read_lock(lock)
        except FileNotFoundError:
            return
        if now == identity and _stale(held, age):
            lock.unlink()
    finally:
        with contextlib.suppress(FileNotFoundError):
            marker.unlink()


def acquire_lock(store: Path) -> Path:
    """Take ``store/sweep.lock`` (an atomic, exclusive create); a stale lock (its process gone, this
    host) is taken over by exactly one contender (:func:`_take_over`). StoreError when it is held, or
    when 50 attempts have not taken it (a stale lock that other sweeps keep taking over)."""
    import time

    lock = Path(store) / LOCK
    held = None
    for attempt in range(50):
        try:
            _write_lock(lock)
            return lock
        except FileExistsError:
            pass
        try:
            held, identity, age = _read_lock(lock)
        except FileNotFoundError:
            continue  # released meanwhile: try again
        if not _stale(held, age):
            held = held or {}
            raise StoreError(f"STORE: {show(store)} is being written by another sweep (pid {held.get('pid')} on "
                             f"{held.get('host')}); two sweeps never write one store (if that run is gone, "
                             f"remove {show(lock)})") from None
        _take_over(lock, identity)
        time.sleep(0.001 * attempt)
    raise StoreError(f"STORE: could not take the lock {show(lock)} (a stale lock that other sweeps keep "
                     "taking over); try again")


def release_lock(lock: Path) -> None:
    with contextlib.suppress(OSError, ValueError):
        if json.loads(lock.read_text()).get("pid") == os.getpid():
            lock.unlink()


# ---------------------------------------------------------------- creating, opening, writing


def unreadable_store(path) -> str | None:
    """Why the directory ``path`` is not a readable redkin sweep store (None: it is one): its zarr.json
    missing or not JSON, no attribute table, or another format."""
    p = Path(path)
    try:
        meta = json.loads((p / "zarr.json").read_text())
    except FileNotFoundError:
        return "it has no zarr.json"
    except (OSError, ValueError) as exc:
        return f"its zarr.json cannot be read ({type(exc).__name__}: {' '.join(str(exc).split())[:80]})"
    attrs = meta.get("attributes") if isinstance(meta, dict) else None
    if not isinstance(attrs, dict):
        shown = json.dumps(attrs)[:40] if isinstance(meta, dict) else f"in a {type(meta).__name__}"
        return f"its zarr.json has no attribute table (attributes is {shown})"
    if attrs.get("format") != FORMAT:
        return f"its format is {attrs.get('format')!r}, expected {FORMAT!r}"
    return None


def is_store(path) -> bool:
    return unreadable_store(path) is None


def _layout(group, D: int, k: int, n: int, batch: int, names) -> None:
    chunk1, chunkk, chunkn = (batch,), (batch, k), (batch, n)
    group.create_array("x", shape=(D, k), chunks=chunkk, dtype="float64")
    values = group.create_group("values")
    for name in names:
        values.create_array(name, shape=(D,), chunks=chunk1, dtype="float64", fill_value=np.nan)
    for name in ("window_lower", "window_upper"):
        group.create_array(name, shape=(D, n), chunks=chunkn, dtype="float64", fill_value=np.nan)
    group.create_array("status", shape=(D,), chunks=chunk1, dtype="int8", fill_value=PENDING)
    group.create_array("reason", shape=(D,), chunks=chunk1, dtype=str, fill_value="")
    group.create_array("run", shape=(D,), chunks=chunk1, dtype="int16", fill_value=0)
    group.create_array("seconds", shape=(D,), chunks=chunk1, dtype="float64", fill_value=np.nan)


def check_new_store(path, overwrite: bool = False) -> Path:
    """Check, before any work, that a new store may be written at ``path``: a new or empty directory,
    or (``overwrite``) any directory; an existing store needs --resume or --overwrite. A symbolic link
    to a directory stands for that directory (returned resolved); a link to nothing is refused."""
    p = check_directory(path, "--out", overwrite=True, kind=KIND)
    if p.is_symlink():
        if not p.is_dir():
            raise StoreError(f"--out: {show(p)} is a symbolic link to {show(os.readlink(p))}, which is not a "
                             "directory; give a directory or a new path")
        p = check_directory(p.resolve(), "--out", overwrite=True, kind=KIND)
    if p.exists() and any(p.iterdir()) and not overwrite:
        what = "a sweep store" if is_store(p) else "not empty"
        raise StoreError(f"--out: {show(p)} is {what}; use --resume to continue it or {OVERWRITE_OPTION} to "
                         "replace it (everything in it is deleted)")
    return p


#: Chunks of ``x`` written by one call when a store is created (zarr writes a call's chunks concurrently).
X_BLOCK = 64


def _remove_tree(path: Path, settle: float = 0.2, patience: float = 5.0) -> None:
    """Remove ``path`` and keep removing it until it has stayed absent for ``settle`` seconds: a write
    that zarr still had in flight when another one failed may create it again."""
    import time

    t0 = gone_since = time.monotonic()
    while time.monotonic() - t0 < patience:
        if path.exists():
            shutil.rmtree(path, ignore_errors=True)
            gone_since = time.monotonic()
        elif time.monotonic() - gone_since >= settle:
            return
        time.sleep(0.02)


def create_store(path, settings: dict, X: np.ndarray, batch: int, names, n: int, overwrite: bool = False) -> Path:
    """A new store at ``path`` holding the designs X (D, k), locked by this process; returns the lock.

    Built in a temporary sibling and renamed into place, so a store either exists whole or not at all;
    an existing store is replaced only with ``overwrite`` (and only when no sweep holds it).
    """
    import zarr

    p = check_new_store(path, overwrite)
    parent = p.resolve().parent if p.exists() else (p.parent if str(p.parent) else Path("."))
    old_lock = acquire_lock(p) if overwrite and is_store(p) else None  # never replace a store in use
    tmp, swapped = None, False
    # The temporary is removed however creation ends (also by Ctrl-C or SIGTERM mid-write). A signal is
    # handled between zarr calls only (signals_deferred): a call's chunk writes run on zarr's IO thread,
    # and an interrupt inside the call would leave them writing into the temporary after its removal.
    try:
        with signals_deferred():  # the temporary's name is kept before a signal can end creation
            tmp = Path(tempfile.mkdtemp(prefix=f".{safe_component(p.name)}.", suffix=".redkin-tmp", dir=parent))
        try:
            D, k = X.shape
            with signals_deferred():
                group = zarr.open_group(str(tmp), mode="w")
                _layout(group, D, k, n, batch, names)
            for lo in range(0, D, X_BLOCK * batch):  # a bounded number of chunk writes in flight
                with signals_deferred():
                    write_x(group, lo, X[lo:lo + X_BLOCK * batch])
            with signals_deferred():
                group.attrs.update({"format": FORMAT, "settings": settings, "fingerprint": fingerprint(settings),
                                    "batch": int(batch), "value_names": list(names), "runs": 0,
                                    "redkin": __version__, EVERY_CHUNK: True,
                                    "field_fingerprints": field_fingerprints(settings)})
            (tmp / MARKER).write_text(f"written by redkin {KIND}; a zarr store of design evaluations\n")
            _write_lock(tmp / LOCK)
        except OSError as exc:  # a full disk, a quota, ...: nothing of the new store is kept
            _remove_tree(tmp)
            raise OSError(exc.errno, f"{exc.strerror or exc} while creating the store (nothing was kept)",
                          str(p)) from None
        if old_lock is not None or (overwrite and p.exists() and any(p.iterdir())):  # replace, as asked
            aside = Path(tempfile.mkdtemp(prefix=f".{safe_component(p.name)}.", suffix=".redkin-old", dir=parent))
            os.rmdir(aside)
            os.rename(p, aside)
            os.rename(tmp, p)
            shutil.rmtree(aside, ignore_errors=True)
        else:
            try:  # a new (or empty) directory only: never over a store another sweep created meanwhile
                os.rename(tmp, p)
            except OSError as exc:
                if exc.errno not in (errno.ENOTEMPTY, errno.EEXIST):
                    raise
                raise StoreError(f"--out: {show(p)} was created by another sweep meanwhile; two sweeps never "
                                 "write one store") from None
        swapped = True
    finally:
        if tmp is not None and not swapped:
            _remove_tree(tmp)  # chunk writes zarr still had in flight may create it again meanwhile
        elif tmp is not None and tmp.exists():
            shutil.rmtree(tmp, ignore_errors=True)
        if old_lock is not None and not swapped:
            release_lock(old_lock)
    return p / LOCK


def open_store(path, mode: str = "r", check: bool = False):
    """The zarr group of a sweep store (StoreError when ``path`` is none); ``check``: and its metadata
    trusted (:func:`check_store`)."""
    import zarr

    p = Path(path)
    if not p.is_dir():
        raise StoreError(f"STORE: {show(p)} does not exist or is not a directory")
    why = unreadable_store(p)
    if why is not None:
        raise StoreError(f"STORE: {show(p)} is not a readable redkin sweep store: {why}")
    try:
        group = zarr.open_group(str(p), mode=mode)
    except Exception as exc:  # metadata that zarr cannot read
        raise _edited(p, f"its zarr metadata cannot be read ({type(exc).__name__}: {' '.join(str(exc).split())[:120]})") from None
    if check:
        try:
            check_store(group, p)
        except StoreError:
            raise
        except Exception as exc:  # metadata of a form check_store does not expect
            raise _edited(p, f"its metadata cannot be read ({type(exc).__name__}: "
                             f"{' '.join(str(exc).split())[:120]})") from None
    return group


def check_settings(group, settings: dict, path) -> None:
    """Refuse a store written for another model or other settings (one line naming what differs)."""
    stored = dict(group.attrs.get("settings", {}))
    if group.attrs.get("fingerprint") == fingerprint(settings):
        return
    differ = [k for k in sorted(set(stored) | set(settings)) if stored.get(k) != settings.get(k)]
    first = differ[0] if differ else "settings"
    detail = (f"model: stored {stored.get('model')!r} (document {str(stored.get('model_hash'))[:12]}), this run "
              f"{settings.get('model')!r} (document {str(settings.get('model_hash'))[:12]})") if first in ("model", "model_hash") \
        else f"{first}: stored {stored.get(first)!r}, this run {settings.get(first)!r}"
    raise StoreError(f"STORE: {show(path)} belongs to another sweep ({detail}; differs in {', '.join(differ)}); "
                     "give a new --out or the same settings")


#: The attribute that says every chunk of a finished batch is on disk (written with write_empty_chunks;
#: a store of an earlier version may omit a chunk equal to its fill value: only its status, run and
#: seconds chunks are then required).
EVERY_CHUNK = "every_chunk"
_ALWAYS_STORED = ("status", "run", "seconds")


def per_design_arrays(group) -> list[str]:
    """The names (group paths) of the arrays holding one row per design, ``status`` last."""
    names = [f"values/{n}" for n in group.attrs["value_names"]]
    return names + ["window_lower", "window_upper", "reason", "run", "seconds", "status"]


def _chunk_file(path: Path, arr, name: str, b: int) -> Path:
    return Path(path) / name / arr.metadata.encode_chunk_key((b,) + (0,) * (arr.ndim - 1))


def _batch_rows(b: int, batch: int, D: int) -> str:
    return f"designs {b * batch + 1}-{min(D, (b + 1) * batch)}"


def read_rows(group, path, name: str, batches=None) -> tuple[np.ndarray, dict]:
    """(the array ``name`` of the store, {batch: why its chunk is unusable}) for the ``batches`` that
    must be on disk (default: none): a missing chunk there, or one that cannot be decoded anywhere
    (truncated, overwritten), is reported, never read as its fill value; its rows hold the fill value."""
    arr = group[name]
    batch = int(group.attrs["batch"])
    nb = -(-arr.shape[0] // batch)
    bad = {}
    for b in () if batches is None else batches:
        if not _chunk_file(path, arr, name, b).is_file():
            bad[b] = f"chunk {name}/{arr.metadata.encode_chunk_key((b,) + (0,) * (arr.ndim - 1))} " \
                     f"({_batch_rows(b, batch, arr.shape[0])}) is missing"
    try:
        data = arr[:]
    except Exception:  # a chunk that cannot be decoded: find which, the others are read as they are
        data = np.full(arr.shape, arr.fill_value, dtype=arr.dtype)
        for b in range(nb):
            lo, hi = b * batch, min(arr.shape[0], (b + 1) * batch)
            try:
                data[lo:hi] = arr[lo:hi]
            except Exception as exc:
                key = arr.metadata.encode_chunk_key((b,) + (0,) * (arr.ndim - 1))
                bad[b] = (f"chunk {name}/{key} ({_batch_rows(b, batch, arr.shape[0])}) is unreadable "
                          f"({type(exc).__name__}: {' '.join(str(exc).split())[:80]})")
    return data, bad


def finished_batches(group, path=None) -> np.ndarray:
    """(batches,) bool: every design of the batch has a status (written last) and, with ``path``, every
    chunk of the batch is on disk and readable (a batch with a missing or damaged chunk is pending
    again: :func:`read_store`)."""
    if path is None:
        status, damaged = group["status"][:], {}
    else:
        data, damaged = read_store(group, path)
        status = data["status"]
    batch = int(group.attrs["batch"])
    nb = -(-status.size // batch)
    pad = np.full(nb * batch, 0, np.int8)
    pad[:status.size] = status
    finished = (pad.reshape(nb, batch) != PENDING).all(axis=1)
    finished[list(damaged)] = False
    return finished


def read_store(group, path) -> tuple[dict, dict]:
    """({array name: data} of every per-design array and ``x``, {batch: why}) with the batches whose
    status says finished but one of whose chunks is missing or unreadable (``status`` unreadable: that
    batch too). Each array is read once."""
    data = {}
    data["status"], damaged = read_rows(group, path, "status")
    batch = int(group.attrs["batch"])
    nb = -(-data["status"].size // batch)
    pad = np.full(nb * batch, 0, np.int8)
    pad[:data["status"].size] = data["status"]
    done = [b for b in np.flatnonzero((pad.reshape(nb, batch) != PENDING).all(axis=1)) if b not in damaged]
    every = bool(group.attrs.get(EVERY_CHUNK))
    for name in ["x"] + per_design_arrays(group)[:-1]:
        data[name], bad = read_rows(group, path, name, done if every or name in _ALWAYS_STORED else ())
        for b, why in bad.items():
            damaged.setdefault(b, why)
    for b, why in _ok_without_value(group, data, done, batch).items():  # a lost chunk read as its fill value
        damaged.setdefault(b, why)
    return data, dict(sorted(damaged.items()))


def _ok_without_value(group, data: dict, done, batch: int) -> dict:
    """{batch: why} of the finished batches with a design whose status is ok but one of whose values is
    not finite: never a result (an ok design has every value finite, objectives.evaluate_design), so
    the value's chunk was lost or edited."""
    D = data["status"].size
    bad = {}
    for name in group.attrs["value_names"]:
        lost = (data["status"] == OK) & ~np.isfinite(data[f"values/{name}"])
        for b in sorted(set((np.flatnonzero(lost) // batch).tolist()) & set(int(b) for b in done)):
            bad.setdefault(b, f"values/{name} of {_batch_rows(b, batch, D)} is not finite although their "
                              "status is ok (a chunk was lost or edited)")
    return bad


def damaged_batches(group, path) -> dict:
    """{batch: why} of :func:`read_store`."""
    return read_store(group, path)[1]


def _major_minor(version) -> tuple[int, int] | None:
    parts = str(version).split(".")
    try:
        return int(parts[0]), int(parts[1])
    except (IndexError, ValueError):
        return None


def field_fingerprints(settings: dict) -> dict:
    """{field: SHA-256 of its value}: names the field of an edited store."""
    return {k: fingerprint({k: v}) for k, v in settings.items()}


def _edited(path, what: str) -> StoreError:
    return StoreError(f"STORE: {show(path)}: {what}; the store was edited or damaged after redkin wrote it "
                      f"(start a new --out, or {OVERWRITE_OPTION})")


def check_store(group, path) -> None:
    """Refuse, in one line naming the field, a store whose metadata this redkin cannot trust: written
    by a newer redkin (its attrs["redkin"]), settings that are not the ones fingerprinted, or metadata
    whose types or shapes are not those :func:`create_store` writes."""
    from .objectives import OBJECTIVES

    attrs = dict(group.attrs)
    written = attrs.get("redkin")
    if written is not None:
        mine, theirs = _major_minor(__version__), _major_minor(written)
        if theirs is None or (mine is not None and theirs > mine):
            raise StoreError(f"STORE: {show(path)} was written by redkin {written!r}, which this redkin "
                             f"{__version__} cannot read (format {FORMAT}); open it with that version or newer")
    settings = attrs.get("settings")
    if not isinstance(settings, dict):
        raise _edited(path, f"attribute settings is {type(settings).__name__}, expected a table")
    if attrs.get("fingerprint") != fingerprint(settings):
        kept = attrs.get("field_fingerprints")
        fields = sorted(k for k in set(settings) | set(kept) if kept.get(k) != field_fingerprints(settings).get(k)) \
            if isinstance(kept, dict) else []
        raise _edited(path, (f"settings field{'s' if len(fields) > 1 else ''} {', '.join(fields)} " if fields
                             else "its settings ") + ("no longer matches" if len(fields) == 1 else "no longer match")
                      + " the fingerprint the sweep stored")
    objectives, names = settings.get("objectives"), attrs.get("value_names")
    if not isinstance(objectives, list) or not objectives or any(o not in OBJECTIVES for o in objectives):
        raise _edited(path, f"settings field objectives is {objectives!r}, expected names from {', '.join(OBJECTIVES)}")
    if not isinstance(names, list) or any(n not in OBJECTIVES for n in names) or names[:len(objectives)] != objectives:
        raise _edited(path, f"attribute value_names is {names!r}, expected the objectives {objectives} and constrained values")
    variables, D = settings.get("variables"), settings.get("count")
    if not isinstance(variables, dict) or not variables:
        raise _edited(path, f"settings field variables is {variables!r}, expected a table of design variables")
    if not isinstance(D, int) or isinstance(D, bool) or D < 1:
        raise _edited(path, f"settings field count is {D!r}, expected a positive integer")
    for key, kind in (("model", str), ("sampler", str), ("seed", int)):
        if not isinstance(settings.get(key), kind):
            raise _edited(path, f"settings field {key} is {settings.get(key)!r}, expected a {kind.__name__}")
    batch = attrs.get("batch")
    if not isinstance(batch, int) or isinstance(batch, bool) or batch < 1:
        raise _edited(path, f"attribute batch is {batch!r}, expected a positive integer")
    runs = attrs.get("runs", 0)
    if not isinstance(runs, int) or isinstance(runs, bool) or not 0 <= runs < 2**15 - 1:
        raise _edited(path, f"attribute runs is {runs!r}, expected an integer from 0 to {2**15 - 2}")
    if EVERY_CHUNK in attrs and attrs[EVERY_CHUNK] is not True:  # written true; only an earlier store omits it
        raise _edited(path, f"attribute {EVERY_CHUNK} is {attrs[EVERY_CHUNK]!r}, expected true")
    if not isinstance(attrs.get("redkin", ""), str):
        raise _edited(path, f"attribute redkin is {attrs.get('redkin')!r}, expected a version string")
    if not isinstance(attrs.get("field_fingerprints", {}), dict):
        raise _edited(path, f"attribute field_fingerprints is {attrs.get('field_fingerprints')!r}, expected a table")
    expected = {"x": (D, len(variables))}
    try:
        arrays = {n: group[n] for n in ["x"] + per_design_arrays(group)}
    except KeyError as exc:
        raise _edited(path, f"array {exc.args[0]!r} is missing") from None
    for name, arr in arrays.items():
        want = expected.get(name, (D,) + tuple(arr.shape[1:]))
        if tuple(arr.shape) != want or arr.chunks[0] != batch:
            raise _edited(path, f"array {name} has shape {tuple(arr.shape)} in chunks of {arr.chunks[0]}, "
                                f"expected {want} in chunks of {batch}")


def write_x(group, lo: int, X: np.ndarray) -> None:
    """Store designs X (B, k) from row ``lo`` on (every chunk written, also one of zeros)."""
    group["x"].with_config({"write_empty_chunks": True})[lo:lo + X.shape[0]] = X


def write_pending(group, b: int) -> None:
    """Mark every design of batch ``b`` pending again (its results are not trusted)."""
    batch = int(group.attrs["batch"])
    lo = b * batch
    hi = min(group["status"].shape[0], lo + batch)
    group["status"].with_config({"write_empty_chunks": True})[lo:hi] = np.full(hi - lo, PENDING, np.int8)


def _put(group, name: str, b: int, value) -> None:
    """Rows of batch ``b`` of array ``name``: its chunk, written also when it equals the fill value (so
    that a missing chunk always means damage)."""
    lo = b * int(group.attrs["batch"])
    group[name].with_config({"write_empty_chunks": True})[lo:lo + len(value)] = value


def _put_many(group, b: int, items) -> None:
    """:func:`_put` of every (name, value) of ``items``, their chunks written concurrently: one wait
    for zarr's I/O thread instead of one per array (7 chunks of a batch of B: 83-131 ms -> 27-75 ms
    per batch on a loaded 2-core machine). Returns once every chunk is on disk."""
    try:
        from zarr.core.sync import sync

        arrays = [(group[name]._async_array.with_config({"write_empty_chunks": True}), value) for name, value in items]
    except (ImportError, AttributeError):  # a zarr without these: one array after the other
        for name, value in items:
            _put(group, name, b, value)
        return
    import asyncio

    lo = b * int(group.attrs["batch"])

    async def put_all():
        await asyncio.gather(*(a.setitem(slice(lo, lo + len(v)), v) for a, v in arrays))

    sync(put_all())


def write_results(group, b: int, result: dict, run: int) -> None:
    """Store every array of batch ``b``'s result (objectives.evaluate_batch) but ``status``: what a
    worker writes itself (its batch is not finished until :func:`write_status`)."""
    size = result["status"].size
    _put_many(group, b, [(f"values/{name}", result["values"][:, j]) for j, name in enumerate(group.attrs["value_names"])]
              + [("window_lower", result["lower"]), ("window_upper", result["upper"]),
                 ("reason", np.asarray(result["reason"], dtype=str)), ("run", np.full(size, run, np.int16)),
                 ("seconds", result["seconds"])])


def write_status(group, b: int, status: np.ndarray) -> None:
    """Record batch ``b`` finished: its ``status`` chunk, written last and only by the lock holder."""
    _put(group, "status", b, np.asarray(status, np.int8))


def write_batch(group, b: int, result: dict, run: int) -> None:
    """Store the result of batch ``b`` (objectives.evaluate_batch), ``status`` last."""
    write_results(group, b, result, run)
    write_status(group, b, result["status"])


def lock_text(store) -> str | None:
    """The text of ``store``'s lock (None: none, or unreadable): who holds the store now, and since
    which acquisition (its token)."""
    try:
        return (Path(store) / LOCK).read_text()
    except (OSError, UnicodeDecodeError):
        return None
