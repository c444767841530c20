"""The one atomic writer: an output is the old one or the new one, never half of either.

Files and directories are written under a hidden temporary name beside their destination
(``.NAME.XXXXXX.tmp``) and renamed into place when complete; a failure removes the temporary.
New files get the usual ``0666 & ~umask`` mode (``mkstemp`` would leave them private). Pure
standard library: the odometry command, which never imports MuJoCo, writes through it too.

Every output directory carries ``manifest.json``: each file rover-sim wrote there, with its size
and SHA-256. ``not_ours`` reads it back, so that ``force`` replaces a directory only when all it
holds is what rover-sim wrote, unchanged: a notebook put beside a run, or an edited file, keeps the
whole directory. A file is replaced only by a file: never a device, a FIFO, a socket, a link or a
directory (``check_file_replaceable``; ``atomic_file`` checks again just before its rename). A
Rerun recording is known by its header (``is_recording``).

Errors are ``rover_sim.errors``' typed ones, carrying the path and the reason and naming no
command-line flag (the CLI puts them in its flag words).
"""

from __future__ import annotations

import hashlib
import json
import os
import re
import shutil
import stat
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

from rover_sim.errors import (
    OutputError,
    OutputExistsError,
    OutputNotOursError,
    OutputNotWritableError,
)

__all__ = ["MANIFEST", "TMP_SUFFIX", "atomic_directory", "atomic_file", "check_file_replaceable",
           "check_name", "check_replaceable", "check_signed_file", "check_writable",
           "is_mount_point", "is_recording", "starts_with",
           "kind_of", "lstat", "not_ours", "public_file_mode", "replace_dir", "write_json",
           "write_manifest", "write_text"]

TMP_SUFFIX = ".tmp"
#: The record of an output directory's files, at its top.
MANIFEST = "manifest.json"
WRITER = "rover-sim"
#: The first four bytes of a Rerun recording (.rrd): the FourCC of rerun-sdk 0.41's encoder
#: (``RRF2``, as a real recording starts) and the two older ones its decoder still names.
RECORDING_FOURCCS = (b"RRF2", b"RRF1", b"RRF0")


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def public_file_mode() -> int:
    """The mode a new file gets from ``open`` under the process's umask (mkstemp's are 0600)."""
    return 0o666 & ~_umask()


@contextmanager
def atomic_file(path: str | os.PathLike[str], *, durable: bool = False) -> Iterator[Path]:
    """Yield a temporary path beside ``path``; write it; on leaving it replaces ``path``.

    ``durable``: fsync the file before the rename (a record that must survive a power cut or a
    kill -9 of the machine, such as a sweep's run file). The temporary keeps ``path``'s suffix
    before ``.tmp`` so that writers which look at the suffix (matplotlib) still work.
    """
    path = Path(path)
    check_name(path)
    fd, tmp_name = tempfile.mkstemp(prefix=f".{path.name}.", suffix=path.suffix + TMP_SUFFIX,
                                    dir=path.resolve().parent)
    os.close(fd)
    tmp = Path(tmp_name)
    try:
        yield tmp
        if durable:
            with open(tmp, "rb+") as f:
                os.fsync(f.fileno())
        os.chmod(tmp, public_file_mode())
        _refuse_non_file(path)  # again: a FIFO or a device may have come since the check
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


def write_text(path: str | os.PathLike[str], text: str, *, durable: bool = False) -> None:
    """``text`` into ``path`` atomically (UTF-8)."""
    with atomic_file(path, durable=durable) as tmp:
        tmp.write_text(text, encoding="utf-8")


def write_json(path: str | os.PathLike[str], data: Any, *, durable: bool = False,
               indent: int = 1) -> None:
    """``data`` as JSON (sorted keys) into ``path`` atomically."""
    write_text(path, json.dumps(data, indent=indent, sort_keys=True) + "\n", durable=durable)


@contextmanager
def atomic_directory(out: str | os.PathLike[str]) -> Iterator[Path]:
    """Yield a fresh temporary directory beside ``out``; on leaving it gets its ``manifest.json``
    and replaces ``out`` (``replace_dir``: an old ``out`` goes only after the new one is in place,
    and only if it is all rover-sim's)."""
    out = Path(out)
    check_name(out)
    tmp = Path(tempfile.mkdtemp(prefix=f".{out.name}.", suffix=TMP_SUFFIX,
                                dir=out.resolve().parent))
    try:
        yield tmp
        write_manifest(tmp)
        replace_dir(tmp, out)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise


def lstat(path: str | os.PathLike[str]) -> os.stat_result | None:
    """``os.lstat(path)``, or None where nothing is there; a name the system cannot take (too
    long, a loop of links, a directory that may not be searched) is an
    ``OutputNotWritableError`` in the system's words, not a raw ``OSError``."""
    try:
        return os.lstat(path)
    except (FileNotFoundError, NotADirectoryError):
        return None
    except OSError as exc:
        raise OutputNotWritableError(path, f"cannot be used as a name here ({exc.strerror})"
                                     ) from None
    except ValueError:  # an embedded NUL
        raise OutputNotWritableError(path, "cannot be used as a name (it holds a NUL "
                                     "character)") from None


def check_name(path: str | os.PathLike[str]) -> None:
    """Refuse a name the system cannot take: each part at most its file system's NAME_MAX
    bytes, the path at most PATH_MAX (``OutputNotWritableError``)."""
    path = Path(path)
    parent = _existing_parent(path)
    try:
        name_max = os.pathconf(parent, "PC_NAME_MAX")
        path_max = os.pathconf(parent, "PC_PATH_MAX")
    except (OSError, ValueError):
        name_max, path_max = 255, 4096
    for part in path.parts:
        if len(os.fsencode(part)) > name_max:
            raise OutputNotWritableError(path, f"has a name of {len(os.fsencode(part))} bytes; "
                                         f"the file system takes at most {name_max} a name")
    if len(os.fsencode(os.path.abspath(path))) >= path_max:
        raise OutputNotWritableError(path, f"is a path of more than {path_max} bytes, too long "
                                     "for the system")
    lstat(path)


def _existing_parent(path: Path) -> Path:
    for parent in Path(os.path.abspath(path)).parents:
        try:
            if stat.S_ISDIR(os.stat(parent).st_mode):
                return parent
        except (OSError, ValueError):  # missing, or itself a name too long
            continue
    return Path("/")


def kind_of(mode: int) -> str:
    """What an ``st_mode`` is, in words (``"a FIFO"``, ``"a regular file"``)."""
    kinds = ((stat.S_ISREG, "a regular file"), (stat.S_ISDIR, "a directory"),
             (stat.S_ISLNK, "a symbolic link"), (stat.S_ISFIFO, "a FIFO (named pipe)"),
             (stat.S_ISSOCK, "a socket"), (stat.S_ISCHR, "a character device"),
             (stat.S_ISBLK, "a block device"))
    return next((words for test, words in kinds if test(mode)), "not a regular file")


def _refuse_non_file(path: Path) -> None:
    """Refuse to replace anything at ``path`` but a regular file (``OutputNotOursError``)."""
    st = lstat(path)
    if st is not None and not stat.S_ISREG(st.st_mode):
        raise OutputNotOursError(path, f"is {kind_of(st.st_mode)}")


def check_file_replaceable(path: str | os.PathLike[str], *, force: bool) -> None:
    """Refuse, before any work, a file output that exists without ``force``
    (``OutputExistsError``), or that is no regular file, even with it: a device, a FIFO, a
    socket, a symbolic link or a directory is never replaced (``OutputNotOursError``)."""
    path = Path(path)
    check_name(path)
    _refuse_non_file(path)
    if lstat(path) is not None and not force:
        raise OutputExistsError(path, "exists")


def check_writable(path: str | os.PathLike[str]) -> None:
    """Refuse, before any work, a path whose directory cannot be written
    (``OutputNotWritableError``): the real test, making and removing a temporary directory
    there."""
    check_name(path)
    parent = Path(path).resolve().parent
    try:
        os.rmdir(tempfile.mkdtemp(prefix=".check.", dir=parent))
    except OSError as exc:
        raise OutputNotWritableError(path, f"is in {parent}, which cannot be written "
                                     f"({exc.strerror})") from None


def _mount_points() -> set[str]:
    """Every mount point of this process's mount namespace (Linux; empty elsewhere). Bind mounts
    included, which ``os.path.ismount`` misses when they stay on one device."""
    try:
        with open("/proc/self/mountinfo", "rb") as f:
            fields = [line.split(b" ") for line in f]
    except OSError:
        return set()
    # field 5 is the mount point, with space, tab, newline and backslash octal-escaped
    return {os.fsdecode(re.sub(rb"\\([0-7]{3})", lambda m: bytes([int(m[1], 8)]), f[4]))
            for f in fields if len(f) > 4}


def is_mount_point(path: str | os.PathLike[str]) -> bool:
    """True if ``path`` is a mount point (which no rename can move or replace)."""
    return os.path.ismount(path) or str(Path(path).resolve()) in _mount_points()


def check_replaceable(out: str | os.PathLike[str]) -> None:
    """Refuse, before any work, an existing ``out`` that the final rename could not move aside:
    a mount point, a symbolic link, a device, FIFO or socket, or a directory in a sticky
    directory owned by someone else."""
    out = Path(out)
    st = lstat(out)
    if st is None:
        return
    if stat.S_ISLNK(st.st_mode):
        raise OutputNotOursError(out, "is a symbolic link", remedy="give the directory itself")
    if not stat.S_ISDIR(st.st_mode) and not stat.S_ISREG(st.st_mode):
        raise OutputNotOursError(out, f"is {kind_of(st.st_mode)}")
    if is_mount_point(out):
        raise OutputNotWritableError(out, "is a mount point, which cannot be replaced (outputs "
                                     "are renamed into place)",
                                     remedy="give a new directory inside it")
    parent = out.resolve().parent
    me, parent_stat = os.geteuid(), parent.stat()
    if (parent_stat.st_mode & stat.S_ISVTX and me != 0
            and me not in (st.st_uid, parent_stat.st_uid)):
        raise OutputNotWritableError(out, "belongs to another user in the sticky directory "
                                     f"{parent}, so it cannot be replaced",
                                     remedy="give a new directory")


def replace_dir(tmp: Path, out: Path) -> None:
    """Move the finished directory ``tmp`` to ``out``. An old ``out`` is first renamed aside and
    checked again (``not_ours``: a file added meanwhile keeps it, moved back); it is removed only
    once ``tmp`` is in place. A failure is one ``OutputError`` naming ``out``, nothing left
    aside."""
    os.chmod(tmp, 0o777 & ~_umask())  # mkdtemp makes it private
    st = lstat(out)
    if st is None:
        try:
            os.rename(tmp, out)
        except OSError as exc:
            raise OutputNotWritableError(out, f"cannot be put in place ({exc.strerror})"
                                         ) from None
        return
    if not stat.S_ISDIR(st.st_mode):
        raise OutputNotOursError(out, f"is {kind_of(st.st_mode)}")
    # renamed over an empty placeholder: a name of our own, in the same directory
    old = Path(tempfile.mkdtemp(prefix=f".{out.name}.old.", suffix=TMP_SUFFIX,
                                dir=out.resolve().parent))
    try:
        os.rename(out, old)
    except OSError as exc:
        old.rmdir()
        raise OutputNotWritableError(out, f"cannot be moved aside to be replaced "
                                     f"({exc.strerror})") from None
    reason = not_ours(old)
    if reason is None:
        try:
            os.rename(tmp, out)
        except OSError as exc:
            error = OutputNotWritableError(out, f"cannot be put in place ({exc.strerror})")
        else:
            shutil.rmtree(old, ignore_errors=True)
            return
    else:
        error = OutputNotOursError(out, f"holds {reason}")
    try:
        os.rename(old, out)
    except OSError as exc:
        raise type(error)(out, f"{error.reason}, and the old one could not be moved back from "
                          f"{old} ({exc.strerror})") from None
    raise error


def _sha256(path: Path) -> str:
    with open(path, "rb") as f:
        return hashlib.file_digest(f, "sha256").hexdigest()


def write_manifest(directory: str | os.PathLike[str]) -> None:
    """Record every file under ``directory`` (path relative to it -> bytes and SHA-256) in its
    ``manifest.json``: what rover-sim wrote there, as it wrote it."""
    directory = Path(directory)
    files = {}
    for root, _, names in os.walk(directory):
        for name in names:
            path = Path(root) / name
            rel = path.relative_to(directory).as_posix()
            if rel != MANIFEST:
                files[rel] = {"bytes": path.stat().st_size, "sha256": _sha256(path)}
    write_json(directory / MANIFEST, {"written_by": WRITER, "files": dict(sorted(files.items()))})


def add_to_manifest(directory: str | os.PathLike[str], rel: str) -> None:
    """Record one more file that rover-sim wrote into ``directory`` (e.g. a run's plot or
    recording, written after the run) in its manifest, so that ``force`` may replace the
    directory later; nothing happens where the directory has no rover-sim manifest. An output
    that holds ``directory`` (a reproduction's ``runs/NAME/``), its manifest listing
    ``directory``'s, records the file and the changed manifest too, and so on upwards."""
    home = Path(directory).resolve()
    files = read_manifest(home)
    changed = [home / rel]
    while files is not None:
        for path in changed:
            files[path.relative_to(home).as_posix()] = {"bytes": path.stat().st_size,
                                                        "sha256": _sha256(path)}
        write_json(home / MANIFEST, {"written_by": WRITER, "files": dict(sorted(files.items()))})
        changed.append(home / MANIFEST)
        files = None
        for outer in home.parents:  # the output up that lists this manifest, if any
            listed = read_manifest(outer)
            if listed is not None and changed[-1].relative_to(outer).as_posix() in listed:
                home, files = outer, listed
                break


def read_manifest(directory: str | os.PathLike[str]) -> dict | None:
    """``directory``'s manifest: {relative path: {"bytes", "sha256"}}, or None if it has none
    that rover-sim wrote."""
    try:
        data = json.loads((Path(directory) / MANIFEST).read_text(encoding="utf-8"))
        files = data["files"]
        ok = data["written_by"] == WRITER and all(
            isinstance(v["bytes"], int) and isinstance(v["sha256"], str) for v in files.values())
    except (OSError, ValueError, TypeError, KeyError, AttributeError):
        return None
    return files if ok else None


def not_ours(directory: str | os.PathLike[str], marker: str | None = None) -> str | None:
    """None if ``directory`` is empty or holds only what rover-sim wrote (every file in its
    manifest, unchanged; ``marker``, if given, among them); otherwise what else it holds, as a
    phrase (``"my_notes.md, which rover-sim did not write"``). Cheap checks (names, sizes) first,
    the SHA-256 of every file last."""
    directory = Path(directory)
    if not any(directory.iterdir()):
        return None
    files = read_manifest(directory)
    if files is None:
        return f"files but no rover-sim {MANIFEST}, so it is not a rover-sim output"
    if marker is not None and marker not in files:
        return f"a rover-sim output of another kind (no {marker})"
    needed = {p.as_posix() for rel in files for p in Path(rel).parents} - {"."}
    for root, dirs, names in os.walk(directory):
        here = Path(root).relative_to(directory)
        if not os.access(root, os.W_OK | os.X_OK):
            if here == Path("."):  # the directory itself, not one of its subdirectories
                return "files, and rover-sim may not write in it (no write permission)"
            return f"{here.as_posix()}/, a directory rover-sim may not empty"
        for name in dirs + names:
            path, rel = Path(root) / name, (here / name).as_posix()
            entry = files.get(rel)
            if rel == MANIFEST or (name in dirs and rel in needed and not path.is_symlink()):
                continue
            if entry is None or path.is_symlink() or not path.is_file():
                return f"{rel}, which rover-sim did not write"
            if path.stat().st_size != entry["bytes"]:
                return f"{rel}, changed since rover-sim wrote it"
    for rel, entry in files.items():
        path = directory / rel
        if path.is_file() and _sha256(path) != entry["sha256"]:
            return f"{rel}, changed since rover-sim wrote it"
    return None


def starts_with(path: str | os.PathLike[str], signatures: tuple[bytes, ...]) -> bool:
    """True if ``path`` is a regular file whose first bytes are one of ``signatures`` (all of
    one length); a FIFO or a device is never opened (it could block)."""
    try:
        if not stat.S_ISREG(os.lstat(path).st_mode):
            return False
        with open(path, "rb") as f:
            return f.read(len(signatures[0])) in signatures
    except OSError:
        return False


def is_recording(path: str | os.PathLike[str]) -> bool:
    """True if ``path`` is a regular file that starts as a Rerun recording does
    (``RECORDING_FOURCCS``)."""
    return starts_with(path, RECORDING_FOURCCS)


def check_signed_file(path: str | os.PathLike[str], *, force: bool, suffix: str,
                      signatures: tuple[bytes, ...], what: str) -> None:
    """Refuse, before any work, a file output of a signed format (a Rerun recording, an MCAP
    bag) whose name lacks ``suffix``, that exists without ``force``, that even with it is
    anything but a file of that format (a device, a FIFO, a link, another file), or that lies
    in a directory that cannot be written. ``what`` names the format: ``"a Rerun recording"``."""
    path = Path(path)
    if path.suffix != suffix:
        raise OutputError(path, f"is not a name for {what}", remedy=f"{what} is a FILE{suffix}")
    check_file_replaceable(path, force=force)
    if lstat(path) is not None and not starts_with(path, signatures):
        raise OutputNotOursError(path, f"exists and is not {what}")
    check_writable(path)
