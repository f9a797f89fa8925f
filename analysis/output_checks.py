"""The names Swerve derives for an output, and the checks of an output's
location before anything runs (swerve.analysis.output states the rules and
writes; it takes these from here).

``check_new_file`` and ``check_report_folder`` refuse, with OutputRefused
naming the path and what to do: empty paths, names longer than the
filesystem takes (NAME_MAX, PATH_MAX), a folder where a file belongs (or the
reverse), a missing or non-folder parent, a folder that refuses a test write,
a symbolic link, and an existing output without ``force`` (or, with it, one
that is not Swerve's). The derived names (``.NAME.swerve-tmp.PID``,
``.NAME.swerve-lock``) are shortened, with a hash of ``NAME``, where they
would not fit in NAME_MAX.
"""

from __future__ import annotations

import errno
import hashlib
import os
import shutil
from pathlib import Path

TMP_TAG = ".swerve-tmp."
LOCK_TAG = ".swerve-lock"
MARKER = ".swerve-report"
"""The file in a report folder that marks it as Swerve's, listing its files."""

WRITE_ERRNOS = frozenset(
    getattr(errno, name)
    for name in ("ENOSPC", "EDQUOT", "EROFS", "EACCES", "EIO", "EFBIG")
    if hasattr(errno, name)
)
"""The errors of the environment a write meets: a full disk or quota, a
read-only filesystem, permissions, a failing device, a file-size limit."""

_ONLY_WRITES = frozenset(
    getattr(errno, name) for name in ("ENOSPC", "EDQUOT", "EROFS") if hasattr(errno, name)
)
"""Of WRITE_ERRNOS, those only a write can meet (EACCES and EIO also come from reads)."""

_DERIVED_ROOM = len(TMP_TAG) + 10 + len(".old") + len(".png")
"""What Swerve appends to ``.NAME`` at most: the temporary's tag and a pid,
then ``.old`` (a replaced report folder) or ``.png`` (graph.py's PDF step)."""


class OutputRefused(Exception):
    """An output location that cannot be used; nothing was run or written."""


class WriteFailed(Exception):
    """Writing an output failed (e.g. the disk is full); nothing was left behind.

    ``path`` is the output that could not be written, ``reason`` why (the
    system's words), when known."""

    def __init__(self, message: str, path: Path | None = None, reason: str | None = None):
        super().__init__(message)
        self.path = path
        self.reason = reason


def _write_failed(path: Path, reason: str, what: str = "") -> WriteFailed:
    """The one message of a failed write: which output, why, nothing written."""
    path = Path(path)
    message = f"could not write {path}: {reason}; nothing written"
    if what and what != str(path):
        message = f"{what}: {message}"
    return WriteFailed(message, path, reason)


def _reason(err: OSError) -> str:
    return err.strerror or str(err)


def _pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    except (OverflowError, ValueError):
        return False
    return True


def _nearest_folder(path: Path) -> Path:
    """The nearest folder that exists among ``path`` and its parents."""
    for candidate in (path, *path.parents):
        try:
            if candidate.is_dir():
                return candidate
        except OSError:  # e.g. a component longer than NAME_MAX
            continue
    return Path(".")


def _limit(path: Path, name: str, default: int) -> int:
    """The filesystem's ``name`` limit (PC_NAME_MAX, PC_PATH_MAX) where
    ``path`` is, or ``default`` where it cannot be asked."""
    try:
        value = os.pathconf(_nearest_folder(path), name)
    except (OSError, ValueError, AttributeError):
        return default
    return value if isinstance(value, int) and value > 0 else default


def name_max(folder: Path) -> int:
    """The longest file name (bytes) the filesystem of ``folder`` takes."""
    return _limit(Path(folder), "PC_NAME_MAX", 255)


def _size(name: str) -> int:
    return len(os.fsencode(name))


def _hidden_stem(path: Path) -> str:
    """``.NAME``, the start of every name Swerve derives from ``path``'s
    (temporaries, lock); shortened, with a hash of the whole name, when a
    derived name would not fit in the folder's NAME_MAX."""
    stem = f".{path.name}"
    limit = name_max(path.parent)
    if _size(stem) + _DERIVED_ROOM <= limit:
        return stem
    digest = hashlib.sha256(os.fsencode(path.name)).hexdigest()[:12]
    keep = max(limit - _DERIVED_ROOM - len(digest) - 2, 1)
    short = path.name
    while short and _size(short) > keep:
        short = short[:-1]
    return f".{short}~{digest}"


def _temporary(path: Path) -> Path:
    return path.with_name(f"{_hidden_stem(path)}{TMP_TAG}{os.getpid()}")


def _lock_path(path: Path) -> Path:
    return path.with_name(f"{_hidden_stem(path)}{LOCK_TAG}")


def remove_stale_temporaries(path: Path) -> list[Path]:
    """Removes the temporaries of ``path`` left by Swerve processes that died."""
    removed = []
    prefix = f"{_hidden_stem(path)}{TMP_TAG}"
    try:
        entries = list(os.scandir(path.parent))
    except OSError:
        return removed
    for entry in entries:
        if not entry.name.startswith(prefix):
            continue
        pid = entry.name[len(prefix) :].split(".", 1)[0]
        if pid.isdigit() and not _pid_alive(int(pid)):
            target = Path(entry.path)
            if entry.is_dir(follow_symlinks=False):
                shutil.rmtree(target, ignore_errors=True)
            else:
                target.unlink(missing_ok=True)
            removed.append(target)
    return removed


def check_writable_folder(folder: Path, what: str) -> None:
    """Refuses ``folder`` unless a file can be created in it (a real test
    write, so read-only mounts and permissions are both caught: OutputRefused).
    A full disk that takes not even an empty file is WriteFailed."""
    probe = folder / f".swerve-probe.{os.getpid()}"
    try:
        fd = os.open(probe, os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o600)
    except OSError as err:
        if err.errno in WRITE_ERRNOS - {errno.EROFS, errno.EACCES}:
            raise WriteFailed(
                f"{what}: could not write in folder {folder}: {_reason(err)}; nothing written",
                Path(folder),
                _reason(err),
            ) from None
        raise OutputRefused(f"{what}: cannot write in folder {folder} ({_reason(err)})") from None
    os.close(fd)
    os.unlink(probe)


def check_name_lengths(path, what: str, *, folder: bool = False) -> Path:
    """Refuses (OutputRefused) a ``path`` with a name longer than its
    filesystem's NAME_MAX (bytes), or as a whole too long for PATH_MAX once
    Swerve's temporaries (and, for a ``folder``, the files in it) are added."""
    path = Path(path)
    limit = name_max(path.parent)
    for name in path.parts:
        if name in (path.anchor, ".", ".."):
            continue
        if _size(name) > limit:
            shown = name if len(name) <= 40 else f"{name[:20]}...{name[-12:]}"
            raise OutputRefused(
                f"{what}: the name {shown} is {_size(name)} bytes long; a file or folder name "
                f"can be at most {limit} bytes here (the filesystem's NAME_MAX)"
            )
    path_max = _limit(path.parent, "PC_PATH_MAX", 4096)
    room = _DERIVED_ROOM + (2 * _DERIVED_ROOM + 40 if folder else 0)
    if _size(str(path)) + room >= path_max:
        raise OutputRefused(
            f"{what}: the path is {_size(str(path))} bytes long; with Swerve's temporaries "
            f"it must stay under {path_max - room} bytes here (the filesystem's PATH_MAX)"
        )
    return path


def _existing_parent(path: Path, what: str) -> Path:
    """The folder ``path`` goes in: it must exist and be a folder."""
    parent = path.parent
    if not parent.exists():
        raise OutputRefused(f"{what}: no folder {parent}; create it first")
    if not parent.is_dir():
        raise OutputRefused(f"{what}: {parent} is a file, not a folder")
    return parent


def _swerve_kind(path: Path) -> str | None:
    """What kind of Swerve output ``path`` holds, by its content, or None."""
    try:
        with open(path, "rb") as f:
            head = f.read(4096)
    except OSError:
        return None
    suffix = path.suffix.lower()
    if suffix == ".csv" and head.startswith(b"t [s],"):
        return "traces"
    if suffix == ".png" and head.startswith(b"\x89PNG\r\n\x1a\n"):
        return "graph"
    if suffix == ".pdf" and head.startswith(b"%PDF"):
        return "graph"
    if suffix == ".svg" and b"<svg" in head:
        return "graph"
    if suffix == ".dot" and b"digraph" in head:
        return "graph"
    if suffix == ".toml" and head.startswith(b"# S1 covers"):
        return "fit"
    return None


def _given_path(path, what: str, kind: str) -> Path:
    """``path`` as a Path; refuses an empty one, names too long, and a symbolic link."""
    if path is None or str(path) == "":
        raise OutputRefused(f"{what}: an empty path; give a {kind} name")
    path = check_name_lengths(path, what, folder=kind == "folder")
    if path.is_symlink():
        raise OutputRefused(
            f"{what}: {path} is a symbolic link; Swerve does not write through links "
            "(give the target's own path)"
        )
    return path


def check_new_file(path, *, force: bool, what: str, suffixes=()) -> Path:
    """Checks that ``path`` can take a new output file; raises OutputRefused.

    ``what`` names the option (e.g. ``--traces out.csv``) in messages;
    ``suffixes``, when given, are the accepted file suffixes.
    """
    path = _given_path(path, what, "file")
    if suffixes and path.suffix.lower() not in suffixes:
        raise OutputRefused(f"{what}: must be a {' or '.join(suffixes)} file")
    if path.exists():
        if path.is_dir():
            raise OutputRefused(f"{what}: {path} is a folder; give a file name")
        if not force:
            raise OutputRefused(f"{what}: {path} exists; pass --force to replace it")
        if not path.is_file() or _swerve_kind(path) is None:
            raise OutputRefused(
                f"{what}: {path} exists and is not a file Swerve wrote; --force replaces only "
                "Swerve's own outputs: move it away or pick another name"
            )
    parent = _existing_parent(path, what)
    check_writable_folder(parent, what)
    return path


def _is_within(inner: Path, outer: Path) -> bool:
    try:
        inner.resolve().relative_to(outer.resolve())
        return True
    except ValueError:
        return False


def read_marker(folder: Path) -> list[str] | None:
    """The file list of a Swerve report folder, or None if it is not one."""
    try:
        lines = (folder / MARKER).read_text().splitlines()
    except (OSError, UnicodeDecodeError):
        return None
    if not lines or lines[0] != "swerve report":
        return None
    return lines[1:]


def check_report_folder(out, *, force: bool, what: str, protect=()) -> Path:
    """Checks that ``out`` can take a report folder; raises OutputRefused.

    With ``force``, an existing ``out`` must be a report folder Swerve wrote
    (its marker present, no other files in it), and neither the current folder,
    one of its parents, nor a folder holding any of ``protect`` (the scenario
    file, the arm's model).
    """
    out = _given_path(out, what, "folder")
    if out.exists():
        if not out.is_dir():
            raise OutputRefused(f"{what}: {out} exists and is not a folder")
        if not force:
            raise OutputRefused(f"{what}: {out} exists; pass --force to replace it")
        if _is_within(Path.cwd(), out):
            raise OutputRefused(
                f"{what}: {out} is the current folder or holds it; --force never replaces that"
            )
        for kept in protect:
            if kept is not None and _is_within(Path(kept), out):
                raise OutputRefused(
                    f"{what}: {out} holds {kept}, an input of this run; --force never replaces it"
                )
        files = read_marker(out)
        if files is None:
            raise OutputRefused(
                f"{what}: {out} is not a report folder Swerve wrote (no {MARKER} in it); "
                "--force replaces only Swerve's own reports: move it away or pick another name"
            )
        others = sorted(set(os.listdir(out)) - set(files) - {MARKER})
        if others:
            shown = ", ".join(others[:5]) + (", ..." if len(others) > 5 else "")
            raise OutputRefused(
                f"{what}: {out} holds files Swerve did not write ({shown}); --force never "
                "deletes them: move them away first"
            )
    # The nearest folder that exists must be a folder we can write in.
    ancestor = out.parent if str(out.parent) else Path(".")
    while not ancestor.exists():
        ancestor = ancestor.parent
    if not ancestor.is_dir():
        raise OutputRefused(f"{what}: {ancestor} is a file, not a folder")
    check_writable_folder(ancestor, what)
    return out
