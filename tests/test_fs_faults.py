"""Faults of the filesystem, through the real command line (docs/failure_paths.md):

1. a full disk, wherever a write meets it (the lock, a temporary, a report's
   files, the diagram graph), is one plain line, exit 1, and leaves nothing behind;
2. a name longer than the filesystem's NAME_MAX is bad input (exit 2) naming the
   option, and every legal name works (the names Swerve derives from it fit);
3. a failed run's traces never go where a link planted in the shared temporary
   folder points, and their file name is made of safe characters only.
"""

import errno
import os
import re
import stat
import subprocess
from pathlib import Path
from types import SimpleNamespace

import pytest
from cli_runner import swerve

REPO = Path(__file__).resolve().parents[1]
FAILING = (
    (REPO / "scenarios" / "paper.toml")
    .read_text()
    .replace("model_scale = 1.0", "model_scale = 0.05")  # driven deep into S1: the run fails
)
assert "model_scale = 0.05" in FAILING


def mount_tmpfs(folder: Path, options: str) -> None:
    """Mounts a tmpfs on ``folder`` (needs mount rights; skips with the reason otherwise)."""
    folder.mkdir(exist_ok=True)
    done = subprocess.run(
        ["mount", "-t", "tmpfs", "-o", options, "tmpfs", str(folder)], capture_output=True
    )
    if done.returncode != 0:
        pytest.skip(f"cannot mount a tmpfs here: {done.stderr.decode().strip()}")


def unmount(folder: Path) -> None:
    subprocess.run(["umount", str(folder)], capture_output=True)


@pytest.fixture
def tiny(tmp_path):
    """A 64 KiB tmpfs."""
    folder = tmp_path / "tiny"
    mount_tmpfs(folder, "size=64k")
    try:
        yield folder
    finally:
        unmount(folder)


@pytest.fixture
def read_only(tmp_path):
    """A read-only tmpfs: refuses writes even to root."""
    folder = tmp_path / "ro"
    mount_tmpfs(folder, "ro,size=64k")
    try:
        yield folder
    finally:
        unmount(folder)


def fill(folder: Path, free_kib: int = 0) -> None:
    """Fills ``folder``'s filesystem with zeros until ENOSPC, then frees ``free_kib``."""
    filler = folder / "filler"
    with open(filler, "wb", buffering=0) as f:
        try:
            while True:
                f.write(b"\0" * 4096)
        except OSError as err:
            assert err.errno == errno.ENOSPC, err
    if free_kib:
        os.truncate(filler, max(filler.stat().st_size - free_kib * 1024, 0))


def plain_write_failure(done, command: str, *, only_line: bool = True) -> None:
    """Exit 1 and one plain line naming the failed write, no internal error."""
    assert done.returncode == 1, done.stderr
    assert "Traceback" not in done.stderr + done.stdout
    assert "internal error" not in done.stderr, done.stderr
    lines = [line for line in done.stderr.splitlines() if line.startswith(f"swerve {command}: ")]
    assert len(lines) == 1, done.stderr
    assert "could not write" in lines[0], lines[0]
    assert lines[0].endswith("No space left on device; nothing written"), lines[0]
    if only_line:
        assert done.stderr.splitlines() == lines, done.stderr


# 1. A full disk.


@pytest.mark.parametrize(
    "command, args",
    [
        ("simulate", ["--duration", "0.5", "--traces", "{}/t.csv"]),
        ("fit", ["--grid", "60", "--out", "{}/r.toml"]),
        ("paper", ["--duration", "0.5", "--no-animation", "--out", "{}/rep"]),
        ("graph", ["--out", "{}/g.svg"]),
    ],
)
def test_a_full_disk_is_one_plain_line_and_leaves_nothing(tiny, tmp_path, command, args):
    fill(tiny)
    done = swerve(command, *[a.format(tiny) for a in args], cwd=tmp_path, timeout=120)
    plain_write_failure(done, command)
    assert os.listdir(tiny) == ["filler"]  # no lock, no temporary, no partial output


@pytest.mark.parametrize("free_kib", [40, 16])
def test_a_disk_that_fills_during_the_report_leaves_nothing(tiny, tmp_path, free_kib):
    """The lock and the first files fit; a later one (the diagram's PNG after
    its SVG, or the SVG itself) does not."""
    fill(tiny, free_kib)
    done = swerve(
        "paper", "--duration", "0.5", "--no-animation", "--out", str(tiny / "rep"),
        cwd=tmp_path, timeout=120,
    )  # fmt: skip
    plain_write_failure(done, "paper", only_line=False)
    assert "simulated" in done.stderr  # the runs were made: the failure came at writing
    assert os.listdir(tiny) == ["filler"]


def test_every_write_error_of_the_environment_is_write_failed(read_only):
    """A read-only filesystem met at writing (not at the check before the run)
    is WriteFailed too, and the lock is not left."""
    from swerve.analysis.output import WriteFailed, output_lock, write_file

    with pytest.raises(WriteFailed, match="Read-only file system; nothing written"):
        write_file(read_only / "t.csv", lambda tmp: tmp.write_text("t [s],a\n"))
    with pytest.raises(WriteFailed, match=r"could not write .*r\.toml: No space left"):
        with output_lock(read_only.parent / "r.toml", "--out r.toml"):
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
    assert os.listdir(read_only) == [] and os.listdir(read_only.parent) == ["ro"]


# 2. Long names.


def test_a_name_longer_than_name_max_is_bad_input(tmp_path):
    name = "a" * 296 + ".csv"
    done = swerve("simulate", "--duration", "0.2", "--traces", name, cwd=tmp_path)
    assert done.returncode == 2, done.stderr
    assert "Traceback" not in done.stderr and "internal error" not in done.stderr
    assert done.stderr.startswith("swerve simulate: error: --traces ")
    assert "300 bytes" in done.stderr and "at most 255 bytes" in done.stderr
    assert "NAME_MAX" in done.stderr and len(done.stderr.splitlines()) == 1
    assert os.listdir(tmp_path) == []


@pytest.mark.parametrize(
    "args, suffix",
    [
        (["simulate", "--duration", "0.2", "--traces"], ".csv"),
        (["fit", "--grid", "60", "--out"], ".toml"),
        (["graph", "--out"], ".svg"),
        (["graph", "--out"], ".pdf"),
    ],
)
def test_a_legal_255_byte_file_name_works(tmp_path, args, suffix):
    name = "b" * (255 - len(suffix)) + suffix
    done = swerve(*args, name, cwd=tmp_path, timeout=120)
    assert done.returncode == 0, done.stderr
    assert os.listdir(tmp_path) == [name] and (tmp_path / name).stat().st_size > 0


def test_a_legal_240_byte_report_folder_name_works(tmp_path):
    name = "d" * 240
    done = swerve(
        "paper", "--duration", "0.3", "--no-animation", "--out", name, cwd=tmp_path, timeout=120
    )
    assert done.returncode == 0, done.stderr
    assert os.listdir(tmp_path) == [name]
    assert (tmp_path / name / "report.md").is_file()


def test_derived_names_fit_and_stale_ones_are_found(tmp_path):
    from swerve.analysis.output import (
        _lock_path,
        _temporary,
        remove_stale_temporaries,
        write_folder,
    )

    out = tmp_path / ("e" * 255)
    for derived in (_temporary(out), _lock_path(out)):
        assert len(derived.name) + len(".old.png") <= 255
    for force in (False, True):  # --force moves the old folder aside under a derived name
        write_folder(out, lambda tmp: (tmp / "a.txt").write_text("x") and ["a.txt"], force=force)
    dead = _temporary(out).with_name(_temporary(out).name.rsplit(".", 1)[0] + f".{2**22 + 1}")
    dead.mkdir()
    assert remove_stale_temporaries(out) == [dead]
    assert os.listdir(tmp_path) == [out.name]


# 3. Failed traces.


def test_failed_traces_ignore_links_planted_in_the_temporary_folder(
    read_only, tmp_path, monkeypatch
):
    """From a folder that takes no results/, the traces go to a private folder
    of the system's temporary folder, not where planted links point."""
    shared = tmp_path / "shared-tmp"
    victim = tmp_path / "victim"
    shared.mkdir()
    victim.mkdir()
    (shared / "swerve-failed").symlink_to(victim)  # the old fixed name
    (shared / f"swerve-failed-{os.geteuid()}").symlink_to(victim)  # and the per-user one
    (tmp_path / "s.toml").write_text(FAILING)
    monkeypatch.setenv("TMPDIR", str(shared))
    done = swerve("simulate", "--scenario", str(tmp_path / "s.toml"), cwd=read_only, timeout=120)
    assert done.returncode == 1 and "Traceback" not in done.stderr, done.stderr
    assert "internal error" not in done.stderr
    assert os.listdir(victim) == [] and os.listdir(read_only) == []
    (saved,) = re.findall(r"traces written to (\S+\.csv)", done.stderr)
    saved = Path(saved)
    assert saved.is_file() and saved.stat().st_size > 0
    folder = os.lstat(saved.parent)
    assert saved.parent.parent == shared and stat.S_ISDIR(folder.st_mode)
    assert folder.st_uid == os.geteuid() and stat.S_IMODE(folder.st_mode) == 0o700


def test_the_private_folder_is_never_another_users_nor_open(tmp_path):
    from swerve.analysis.output import private_folder

    uid = os.geteuid()
    first = private_folder(tmp_path, "swerve-failed")
    assert first == tmp_path / f"swerve-failed-{uid}"
    assert stat.S_IMODE(first.stat().st_mode) == 0o700
    assert private_folder(tmp_path, "swerve-failed") == first  # reused: it is ours
    first.chmod(0o755)  # open to others: not used
    second = private_folder(tmp_path, "swerve-failed")
    assert second != first and stat.S_IMODE(second.stat().st_mode) == 0o700
    if uid == 0:  # a folder of another user at the name: not used
        first.chmod(0o700)
        os.chown(first, 12345, 12345)
        third = private_folder(tmp_path, "swerve-failed")
        assert third not in (first, second) and third.stat().st_uid == uid


def test_failed_trace_names_are_made_of_safe_characters(tmp_path, monkeypatch):
    from swerve.analysis import run_files
    from swerve.commands import failed_runs

    monkeypatch.setattr(failed_runs, "FAILED_DIR", tmp_path / "failed")
    monkeypatch.setattr(run_files, "write_traces_csv", lambda path, run: path.write_text("t [s]\n"))
    result = SimpleNamespace()
    for label in ["controller's rho +20 %", "torque 60 N m, 1/5 ms", "../..", ""]:
        path = failed_runs.save_failed_traces(result, label, "limits")
        assert path is not None and path.parent == tmp_path / "failed"
        assert re.fullmatch(r"[A-Za-z0-9._-]+", path.name), path.name
        assert not path.name.startswith(".")
    names = sorted(p.name for p in (tmp_path / "failed").iterdir())
    assert any("-controller_s_rho_20-" in n for n in names), names
    assert any("-run-" in n for n in names), names
