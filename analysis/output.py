"""Writing outputs safely: whole or not at all, never over what is not Swerve's.

The rules every writer in Swerve follows:

- A location is checked before anything runs (``check_new_file``,
  ``check_report_folder``): empty paths, names longer than the filesystem
  takes (NAME_MAX, PATH_MAX), a folder where a file belongs (or the reverse), a
  missing or non-folder parent, a folder that refuses a test write, a symbolic
  link, and an existing output without ``force`` are refused with
  OutputRefused, which names the path and what to do.
- A file or folder is built under a temporary name in its own folder
  (``.NAME.swerve-tmp.PID``), then renamed into place: an interrupted or
  failed write (Ctrl-C, SIGTERM, a full disk) leaves no partial output, and
  temporaries of earlier processes that died are removed on the next write.
  When ``NAME`` is so long that a derived name would not fit in NAME_MAX, the
  derived names use a shortened ``NAME`` and a hash of it instead.
- Without ``force`` the final rename never replaces anything (a hard link, which
  fails if the name exists); a lock file (``.NAME.swerve-lock``) makes a second
  writer of the same output refuse while the first runs.
- Every writer holds the output's lock while it writes, and the lock is where
  the environment's write errors (ENOSPC, EDQUOT, EROFS, EACCES, EIO, EFBIG) of
  whatever is written under it become WriteFailed, naming the output, once
  what was created (temporaries, the lock) is removed.
- ``force`` replaces only Swerve's own output: a report folder carrying the
  marker file that Swerve writes in it, holding nothing else; a file whose
  content is of the kind Swerve writes there (a traces CSV, a graph).
"""

from __future__ import annotations

import contextlib
import errno
import os
import shutil
import stat
import tempfile
from pathlib import Path

from swerve.analysis.output_checks import (
    _ONLY_WRITES,
    MARKER,
    TMP_TAG,
    WRITE_ERRNOS,
    OutputRefused,
    WriteFailed,
    _hidden_stem,
    _lock_path,
    _pid_alive,
    _reason,
    _temporary,
    _write_failed,
    check_name_lengths,
    check_new_file,
    check_report_folder,
    check_writable_folder,
    name_max,
    read_marker,
    remove_stale_temporaries,
)

__all__ = [
    "OutputRefused",
    "WriteFailed",
    "check_name_lengths",
    "check_new_file",
    "check_report_folder",
    "check_writable_folder",
    "name_max",
    "output_lock",
    "place_folder",
    "private_folder",
    "read_marker",
    "remove_stale_temporaries",
    "temporary_folder",
    "unique_file",
    "write_file",
    "write_folder",
]


def _is_ours(filename, path: Path) -> bool:
    """Whether ``filename`` (an OSError's) is ``path`` or one of the names
    Swerve makes for it (its lock, its temporaries and what is in them)."""
    if filename is None:
        return True
    try:
        name = Path(os.fsdecode(filename)).absolute()
    except (TypeError, ValueError):
        return False
    path = path.absolute()
    if name == path:
        return True
    temporary, lock = f"{_hidden_stem(path)}{TMP_TAG}", _lock_path(path).name
    for part in (name, *name.parents):
        if part.parent == path.parent and (part.name.startswith(temporary) or part.name == lock):
            return True
    return False


def _as_write_failed(err: BaseException, path: Path, what: str) -> WriteFailed | None:
    """``err`` as a WriteFailed naming the output ``path``, when it is a write
    error of the environment met while writing it; else None."""
    if isinstance(err, WriteFailed):
        # A file written inside this output's temporary (a report's figure)
        # failed: the output as a whole was not written.
        inner = err.path
        tmp = _temporary(path).absolute()
        if inner is not None and tmp in Path(inner).absolute().parents and err.reason:
            return _write_failed(path, err.reason, what)
        return None
    if not isinstance(err, OSError) or err.errno not in WRITE_ERRNOS:
        return None
    filename = getattr(err, "filename", None)
    if _is_ours(filename, path):
        return _write_failed(path, _reason(err), what)
    if err.errno in _ONLY_WRITES:  # a write elsewhere (e.g. a cache): name that file
        return _write_failed(Path(os.fsdecode(filename)), _reason(err))
    return None


_HELD: set[Path] = set()


def _take_lock(lock: Path, path: Path, what: str) -> None:
    """Creates ``lock`` holding this process's pid, or refuses (OutputRefused)
    while a live process holds it; a lock that cannot be written is removed
    (WriteFailed)."""
    for _ in range(3):
        try:
            fd = os.open(lock, os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o644)
        except FileExistsError:
            try:
                pid = int(lock.read_text().strip() or "0")
            except (OSError, ValueError):
                pid = 0
            if pid and _pid_alive(pid) and pid != os.getpid():
                raise OutputRefused(
                    f"{what}: another swerve (pid {pid}) is writing {path}; wait for it to "
                    "finish or pick another name"
                ) from None
            lock.unlink(missing_ok=True)  # stale: its writer died
            continue
        except OSError as err:
            if err.errno in WRITE_ERRNOS:
                raise _write_failed(path, _reason(err), what) from None
            raise OutputRefused(
                f"{what}: cannot write in folder {path.parent} ({_reason(err)})"
            ) from None
        try:
            try:
                data = str(os.getpid()).encode()
                if os.write(fd, data) != len(data):
                    raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
            finally:
                os.close(fd)
        except OSError as err:
            lock.unlink(missing_ok=True)
            raise _write_failed(path, _reason(err), what) from None
        return
    raise OutputRefused(f"{what}: could not lock {path}; try again")


@contextlib.contextmanager
def output_lock(path: Path, what: str):
    """Holds ``.NAME.swerve-lock`` beside ``path`` while writing it; refuses
    (OutputRefused) while another live Swerve process holds it. Re-entrant:
    a command that locks its output for the whole run writes it under the
    same lock.

    Every writer of an output goes through here: a write error of the
    environment (WRITE_ERRNOS) met under the lock, in the lock itself, in a
    temporary, or in a file of a report's temporary folder, leaves as one
    WriteFailed naming ``path``, after the lock is removed (the writers remove
    their temporaries as the error passes)."""
    path = Path(path)
    what = what or str(path)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        if err.errno in WRITE_ERRNOS:
            raise _write_failed(path, _reason(err), what) from None
        raise
    lock = _lock_path(path)
    key = lock.resolve()
    if key in _HELD:
        yield
        return
    _take_lock(lock, path, what)
    _HELD.add(key)
    try:
        yield
    except (OSError, WriteFailed) as err:
        failed = _as_write_failed(err, path, what)
        if failed is None:
            raise
        raise failed from None
    finally:
        _HELD.discard(key)
        lock.unlink(missing_ok=True)


def _place(tmp: Path, path: Path, force: bool, what: str) -> None:
    """Moves the finished ``tmp`` to ``path``: a replace with ``force``, else a
    no-replace link (FileExistsError if something took the name meanwhile)."""
    if force:
        os.replace(tmp, path)
        return
    try:
        os.link(tmp, path)
    except FileExistsError:
        raise OutputRefused(f"{what}: {path} appeared while running; nothing replaced") from None
    except OSError as err:
        if err.errno not in (errno.EPERM, errno.EXDEV, errno.ENOTSUP, errno.EMLINK):
            raise
        if path.exists():  # a filesystem without hard links: check, then rename
            raise OutputRefused(
                f"{what}: {path} appeared while running; nothing replaced"
            ) from None
        os.replace(tmp, path)
        return
    tmp.unlink()


def write_file(path, write, *, force: bool = False, what: str = "") -> Path:
    """Writes a file whole or not at all: ``write(tmp_path)`` fills a temporary
    beside ``path``, which then takes its name (see the module's rules).

    Raises:
        OutputRefused: ``path`` exists (without ``force``) or is locked.
        WriteFailed: writing failed (e.g. no space left); nothing is left behind.
    """
    path = Path(path)
    what = what or str(path)
    remove_stale_temporaries(path)
    tmp = _temporary(path)
    with output_lock(path, what):
        try:
            write(tmp)
            with open(tmp, "rb+") as f:
                os.fsync(f.fileno())
            _place(tmp, path, force, what)
        except OSError as err:
            raise _write_failed(path, _reason(err), what) from None
        finally:
            tmp.unlink(missing_ok=True)
    return path


def unique_file(folder: Path, stem: str, suffix: str, write) -> Path:
    """Writes a new file ``folder/stem[-N]suffix`` that takes no existing name."""
    folder = Path(folder)
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        raise _write_failed(folder, _reason(err)) from None
    for n in range(1, 10000):
        path = folder / (f"{stem}{suffix}" if n == 1 else f"{stem}-{n}{suffix}")
        if path.exists():
            continue
        try:
            return write_file(path, write, what=str(path))
        except OutputRefused:
            continue  # taken meanwhile by another process
    raise WriteFailed(f"no free name for {stem}{suffix} in {folder}")


def private_folder(parent, prefix: str) -> Path:
    """A folder in a shared ``parent`` (the system's temporary folder) that
    only this user can enter: ``PREFIX-UID``, created with mode 0700 if
    missing and used only if it is a real folder (not a symbolic link) owned
    by this user and closed to others; otherwise a new one made by mkdtemp.
    Raises OSError when neither can be made."""
    uid = os.geteuid()
    folder = Path(parent, f"{prefix}-{uid}")
    try:
        os.mkdir(folder, 0o700)  # fails if anything, a link included, holds the name
    except FileExistsError:
        pass
    except OSError:
        return Path(tempfile.mkdtemp(prefix=f"{prefix}-", dir=parent))
    try:
        st = os.lstat(folder)
    except OSError:
        st = None
    if st is not None and stat.S_ISDIR(st.st_mode) and st.st_uid == uid and not st.st_mode & 0o077:
        return folder
    return Path(tempfile.mkdtemp(prefix=f"{prefix}-", dir=parent))


def temporary_folder(out: Path) -> Path:
    """A fresh temporary folder beside ``out`` to build it in."""
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    remove_stale_temporaries(out)
    tmp = _temporary(out)
    if tmp.exists():
        shutil.rmtree(tmp)
    tmp.mkdir(mode=0o755)
    return tmp


def place_folder(tmp: Path, out: Path, files, *, force: bool, what: str) -> None:
    """Marks ``tmp`` as a Swerve report (listing ``files``) and moves it to ``out``."""
    (tmp / MARKER).write_text("\n".join(["swerve report", *sorted(files)]) + "\n")
    if out.exists():
        if not force:
            raise OutputRefused(f"{what}: {out} appeared while running; nothing replaced")
        old = _temporary(out).with_name(f"{_temporary(out).name}.old")
        os.replace(out, old)
        os.replace(tmp, out)
        shutil.rmtree(old, ignore_errors=True)
    else:
        os.rename(tmp, out)


def write_folder(out, fill, *, force: bool = False, what: str = "") -> Path:
    """Writes a folder of outputs whole or not at all: ``fill(tmp)`` writes
    its files into a temporary folder beside ``out`` and returns their names;
    the folder then takes ``out``'s place (place_folder's rules), under the
    output lock. Nothing is left behind if ``fill`` fails."""
    out = Path(out)
    with output_lock(out, what or str(out)):
        tmp = temporary_folder(out)
        try:
            files = fill(tmp)
            place_folder(tmp, out, files, force=force, what=what or str(out))
        except BaseException:
            shutil.rmtree(tmp, ignore_errors=True)
            raise
    return out
