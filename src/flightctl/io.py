"""File input and output: atomic writes, one-line read errors, output checks, folder locks.

- ``write_atomic``: readers see the old file or the whole new one, never half of it.
- ``read_bytes`` / ``read_text`` / ``read_toml``: the one reader of input files: regular files
  only (a named pipe, a device, a folder are refused, never waited on), at most
  ``MAX_INPUT_BYTES``; a missing, unreadable, non-UTF-8 or malformed file is a one-line
  ``ValueError`` naming it.
- ``check_output_folder``: before any work, a folder that cannot be made or written is refused.
- ``FolderLock``: one writer per output folder (a lock file with the writer's PID);
  ``check_unlocked``: a look into a folder before its lock is taken refuses a folder another
  process is writing as that (``FolderBusy``), never by that process's half-made files.
- ``OutputFolder``: what every command that writes a folder shares: the lock, the refusal of a
  folder that holds another command's results (``check_folder``), the manifest that says which
  command owns the folder and whether its run finished (``read_record``), atomic writes, and
  the mark of a run that did not finish.
- ``sha256_file`` and the ``.sha256`` sidecars that record a file's checksum.

A base module: of flightctl it imports only ``flightctl.plugins`` (a manifest lists the
modules of ``--import``).
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import math
import os
import stat
import tempfile
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import TypeVar

import flightctl.plugins as plugins


def write_atomic(path: Path | str, data: bytes | str) -> None:
    """Write a file so that readers see either the old or the whole new content.

    A failure (a full disk, a read-only folder) is an ``OSError`` naming ``path`` (the
    temporary file it was writing is removed)."""
    path = Path(path)
    try:
        _write_atomic(path, data)
    except OSError as exc:
        if exc.errno is None or exc.filename == str(path):
            raise
        # "[Errno 28] No space left on device" alone names no file: name the one being written
        raise type(exc)(exc.errno, exc.strerror, str(path)) from None


def _write_atomic(path: Path, data: bytes | str) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    mode = "wb" if isinstance(data, bytes) else "w"
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, mode) as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())  # the bytes are on disk before the name points at them
        # mkstemp creates the file 0600; give it the permissions an ordinary open() would.
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def parse_toml(text: str, source: str) -> dict:
    """Parsed TOML; a syntax error becomes a one-line ``ValueError`` naming ``source``."""
    try:  # imported here: most commands read no TOML (start-up time)
        import tomllib
    except ModuleNotFoundError:  # Python < 3.11
        import tomli as tomllib
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ValueError(f"{source}: not valid TOML ({exc})") from None
    except RecursionError:  # a document nested thousands of levels deep
        raise ValueError(f"{source}: not valid TOML (nested too deeply)") from None


MAX_INPUT_BYTES = 16 * 1024 * 1024
"""largest input file flightctl reads (specs, scenarios, gain, sensors, bounds and
modeling-error files, linear models): the biggest real one is a few kB"""


def read_bytes(path: str | Path, what: str, max_bytes: int = MAX_INPUT_BYTES) -> bytes:
    """The bytes of the regular file ``path`` (``what`` names it in errors), at most
    ``max_bytes`` of them; anything else is a one-line ``ValueError`` naming it: a missing or
    unreadable file, a folder, a named pipe, a device (a symlink to ``/dev/zero``), a socket,
    a file larger than ``max_bytes``.

    The file is opened without blocking (a named pipe with no writer would wait forever) and
    checked on the open descriptor, so that it cannot be swapped between the check and the read.
    """
    path = Path(path)
    flags = os.O_RDONLY | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_NOCTTY", 0)
    try:
        fd = os.open(path, flags)
    except FileNotFoundError:
        raise ValueError(f"{path}: {what} not found") from None
    except IsADirectoryError:
        raise ValueError(f"{path}: {what} expected, found a folder") from None
    except OSError as exc:
        raise ValueError(f"cannot read {what} {path}: {exc.strerror}") from None
    try:
        info = os.fstat(fd)
        if stat.S_ISDIR(info.st_mode):
            raise ValueError(f"{path}: {what} expected, found a folder")
        if not stat.S_ISREG(info.st_mode):
            raise ValueError(
                f"{path}: {what} expected, found {_file_kind(info.st_mode)}; give a regular file"
            )
        if info.st_size > max_bytes:
            raise ValueError(
                f"{path}: {what} of {info.st_size:,} bytes is larger than the limit of "
                f"{max_bytes:,} bytes"
            )
        if hasattr(os, "set_blocking"):
            os.set_blocking(fd, True)
        chunks, size = [], 0
        while size <= max_bytes:  # a file that grows while it is read stops at the limit too
            chunk = os.read(fd, min(1 << 20, max_bytes + 1 - size))
            if not chunk:
                break
            chunks.append(chunk)
            size += len(chunk)
    except OSError as exc:
        raise ValueError(f"cannot read {what} {path}: {exc.strerror}") from None
    finally:
        os.close(fd)
    if size > max_bytes:
        raise ValueError(f"{path}: {what} is larger than the limit of {max_bytes:,} bytes")
    return b"".join(chunks)


def _file_kind(mode: int) -> str:
    if stat.S_ISFIFO(mode):
        return "a named pipe"
    if stat.S_ISCHR(mode) or stat.S_ISBLK(mode):
        return "a device"
    if stat.S_ISSOCK(mode):
        return "a socket"
    return "a special file"


def read_text(path: str | Path, what: str, max_bytes: int = MAX_INPUT_BYTES) -> str:
    """The text of a UTF-8 file (``read_bytes``: a regular file of at most ``max_bytes``); a
    missing, unreadable or special file, or one that is not UTF-8 text, is a one-line
    ``ValueError`` naming ``what`` and the file."""
    path = Path(path)
    data = read_bytes(path, what, max_bytes)
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as exc:
        line = data[: exc.start].count(b"\n") + 1
        raise ValueError(
            f"{path}: {what} is not UTF-8 text (byte 0x{data[exc.start]:02x} on line {line}); "
            "save it as UTF-8"
        ) from None


def read_toml(path: str | Path, what: str) -> dict:
    """Parsed TOML file; an unreadable file or bad syntax is a one-line ``ValueError``."""
    return parse_toml(read_text(path, what), str(path))


def spec_from_text(text: str, source: str, base_dir: Path | None, from_dict):
    """A spec from TOML text: parsed, then validated by ``from_dict(doc, base_dir)``; every
    error one line starting with ``source``."""
    doc = parse_toml(text, source)
    try:
        return from_dict(doc, base_dir)
    except ValueError as exc:
        raise ValueError(f"{source}: {exc}") from None


def load_spec_file(path: str | Path, what: str, from_text):
    """A spec file read by ``from_text(text, source, base_dir)``, the files it names relative
    to its folder; a missing file or a folder is one line naming ``what``."""
    path = Path(path)
    if not path.exists() or path.is_dir():  # a special file: read_text names what it is
        why = "a folder" if path.is_dir() else "no such file"
        raise ValueError(f"cannot read {what} {path}: {why}")
    return from_text(read_text(path, what), str(path), path.resolve().parent)


def is_empty_folder(path: str | Path) -> bool:
    """``path`` is a folder that holds nothing but a (stale) lock file or leftover temporary
    files of flightctl."""
    path = Path(path)
    return path.is_dir() and all(
        p.name == LOCK_FILE or (p.name.startswith(".flightctl") and p.name.endswith(".tmp"))
        for p in path.iterdir()
    )


def check_output_folder(path: str | Path) -> None:
    """Refuse, before any work, an output folder that cannot be made or written.

    The folder (and its missing parents) is made and a temporary file written in it, then
    whatever the probe made is removed again: a ``ValueError`` such as ``"/proc/x: cannot
    make this folder (No such file or directory)"`` when that fails, or when ``path`` is a file.
    """
    path = Path(path)
    if path.exists() and not path.is_dir():
        raise ValueError(f"{path}: exists and is not a folder")
    made = []
    probe = path
    while not probe.exists():
        made.append(probe)
        if probe.parent == probe:
            break
        probe = probe.parent
    try:
        if not probe.is_dir():
            raise ValueError(f"{path}: {probe} is not a folder")
        try:
            path.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise ValueError(f"{path}: cannot make this folder ({exc.strerror})") from None
        try:
            fd, tmp = tempfile.mkstemp(dir=path, prefix=".flightctl-probe-", suffix=".tmp")
        except OSError as exc:
            raise ValueError(f"{path}: cannot write in this folder ({exc.strerror})") from None
        os.close(fd)
        os.unlink(tmp)
    finally:
        for folder in made:  # deepest first: only what the probe made, and only if empty
            with contextlib.suppress(OSError):
                folder.rmdir()


# ----------------------------------------------------------------------------- checksums
SHA256_SUFFIX = ".sha256"
"""the sidecar of ``name`` is ``name.sha256``: one line ``<hex digest>  <name>`` (the format
of ``sha256sum``, so ``sha256sum -c name.sha256`` checks it too)"""


def sha256_bytes(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()


def sha256_file(path: str | Path) -> str:
    """Hex SHA-256 of a file's bytes."""
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def sidecar(path: str | Path) -> Path:
    """The checksum sidecar of ``path``."""
    path = Path(path)
    return path.with_name(path.name + SHA256_SUFFIX)


def write_checked(path: str | Path, data: bytes) -> None:
    """Write ``data`` atomically, then its checksum sidecar (also atomically). A file whose
    sidecar is missing (the writer stopped between the two) counts as unverified."""
    path = Path(path)
    write_atomic(path, data)
    write_atomic(sidecar(path), f"{sha256_bytes(data)}  {path.name}\n")


def verify_checked(path: str | Path) -> str | None:
    """None when ``path`` matches its sidecar; else why not (a short phrase: "missing", "no
    checksum recorded", "checksum mismatch (the file is damaged)", ...)."""
    path = Path(path)
    if not path.exists():
        return "missing"
    side = sidecar(path)
    try:
        recorded = side.read_text(encoding="ascii").split()
    except FileNotFoundError:
        return f"no checksum recorded ({side.name} missing)"
    except (OSError, UnicodeDecodeError):
        return f"its checksum file {side.name} is unreadable"
    if len(recorded) != 2 or recorded[1] != path.name or len(recorded[0]) != 64:
        return f"its checksum file {side.name} is damaged"
    try:
        actual = sha256_file(path)
    except OSError as exc:
        return f"unreadable ({exc.strerror})"
    if actual != recorded[0]:
        return "checksum mismatch (the file is damaged)"
    return None


# ----------------------------------------------------------------------------- folder locks
T = TypeVar("T")

LOCK_FILE = ".flightctl.lock"
"""the lock file of an output folder (JSON: pid, host, started, command)"""

try:  # POSIX: the holder keeps an flock on the lock file, which the kernel drops when it dies
    import fcntl
except ImportError:  # pragma: no cover - Windows: the PID alone tells a stale lock
    fcntl = None


class FolderBusy(ValueError):
    """An output folder that another live process is writing."""

    def __init__(self, folder: Path, holder: dict):
        self.folder = folder
        self.holder = holder
        pid = holder.get("pid", "?")
        since = holder.get("started")
        when = f", since {time.strftime('%H:%M:%S', time.localtime(since))}" if since else ""
        host = holder.get("host")
        where = f" on {host}" if host and host != _host() else ""
        super().__init__(
            f"{folder} is being written by another flightctl process (PID {pid}{where}{when}); "
            f"wait for it to finish or use another output folder (if no such process runs, "
            f"delete {folder / LOCK_FILE})"
        )


def _host() -> str:
    """This machine's name (as in a lock file)."""
    if hasattr(os, "uname"):
        return os.uname().nodename
    import socket  # pragma: no cover - Windows

    return socket.gethostname()  # pragma: no cover


def _pid_alive(pid: int) -> bool:
    if os.name == "nt":  # os.kill(pid, 0) would send CTRL_C_EVENT there: cannot tell, keep it
        return True
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # it exists, under another user
        return True
    except (OverflowError, ValueError):
        return False
    return True


def _read_holder(fd: int) -> dict:
    os.lseek(fd, 0, os.SEEK_SET)
    data = b""
    while chunk := os.read(fd, 65536):
        data += chunk
    try:
        doc = json.loads(data.decode("utf-8"))
    except (UnicodeDecodeError, ValueError):
        return {}
    return doc if isinstance(doc, dict) else {}


def _flock(fd: int) -> bool | None:
    """True: we hold the flock now; False: someone else does; None: not supported here."""
    if fcntl is None:
        return None
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        return False
    except OSError:  # a file system without flock
        return None
    return True


def _holder(fd: int) -> tuple[dict, bool]:
    """The record of the lock file open as ``fd``, and whether a live process holds it (or,
    without flock and on another host, that cannot be told); if not, it is stale, and this
    process holds its flock until ``fd`` is closed."""
    got = _flock(fd)
    holder = _read_holder(fd)
    pid = holder.get("pid")
    same_host = holder.get("host") in (None, _host())
    alive = isinstance(pid, int) and same_host and _pid_alive(pid)
    return holder, got is False or alive or (got is None and not same_host)


def check_unlocked(folder: str | Path, check: Callable[[], T]) -> T:
    """``check()``, a look into output folder ``folder`` before its lock is taken (a refusal is
    a one-line ``ValueError``), that tells a folder another process is writing from one that
    holds what ``check`` refuses: while that process runs, its files being made (no manifest
    yet) look like files no run recorded, and its manifest says "running", a run to resume. A
    refusal while a live process holds the lock is that process's ``FolderBusy``; otherwise
    ``check`` runs again (the writer may have finished meanwhile) and says what it finds. The
    folder is not changed (a stale lock stays: the command taking the folder takes it over);
    the caller checks again under the lock."""
    try:
        return check()
    except FolderBusy:
        raise
    except ValueError:
        path = Path(folder) / LOCK_FILE
        try:
            fd = os.open(path, os.O_RDONLY)
        except OSError:  # no lock file (or none that can be read): no writer
            return check()
        try:
            holder, live = _holder(fd)
        finally:
            os.close(fd)
        if live:
            raise FolderBusy(Path(folder), holder) from None
        return check()


class FolderLock:
    """One writer per output folder: ``with FolderLock(folder): ...``.

    Taking the lock makes ``folder`` (and its parents) and creates ``folder/.flightctl.lock``
    exclusively (written in full to a temporary file, then hard-linked into place, which fails
    when the name exists: the semantics of ``O_CREAT | O_EXCL``, with no moment at which the
    file exists half written). It records the PID, host, start time and command, and the
    holder keeps an ``flock`` on it. A second writer gets ``FolderBusy`` (a ``ValueError``
    naming the holder's PID). A lock left behind by a process that died (SIGKILL, power
    loss) is stale: its flock is gone and its PID no longer runs on this host; it is taken
    over (``notice`` is told). The lock is released (the file removed) when the ``with``
    block ends, by return or exception; the CLI turns SIGTERM into an exception so that it is
    released then too.
    """

    def __init__(self, folder: str | Path, command: str = "", notice=None):
        self.folder = Path(folder)
        self.path = self.folder / LOCK_FILE
        self.command = command
        self.notice = notice
        self._fd: int | None = None
        self._made: list[Path] = []

    def __enter__(self) -> FolderLock:
        self.acquire()
        return self

    def __exit__(self, *exc) -> None:
        self.release()

    def acquire(self) -> None:
        probe = self.folder
        while not probe.exists() and probe.parent != probe:
            self._made.append(probe)
            probe = probe.parent
        self.folder.mkdir(parents=True, exist_ok=True)
        info = {
            "pid": os.getpid(),
            "host": _host(),
            "started": time.time(),
            "command": self.command,
        }
        for _ in range(20):
            try:
                fd, tmp = tempfile.mkstemp(
                    dir=self.folder, prefix=".flightctl.lock.", suffix=".tmp"
                )
            except FileNotFoundError:
                # Removed since it was made: another writer started at the same time removed
                # the folder it had made (its probe of the folder, or its lock's release).
                self.folder.mkdir(parents=True, exist_ok=True)
                continue
            try:
                os.write(fd, (json.dumps(info) + "\n").encode())
                _flock(fd)  # our own new file: granted (or unsupported)
                try:
                    os.link(tmp, self.path)
                except FileExistsError:
                    os.close(fd)
                    fd = None
                    self._handle_existing()
                    continue
                except OSError:  # no hard links here: plain O_EXCL
                    os.close(fd)
                    fd = None
                    try:
                        fd = os.open(self.path, os.O_CREAT | os.O_EXCL | os.O_RDWR, 0o644)
                    except FileExistsError:
                        self._handle_existing()
                        continue
                    os.write(fd, (json.dumps(info) + "\n").encode())
                    _flock(fd)
                self._fd, fd = fd, None
                return
            finally:
                if fd is not None:
                    os.close(fd)
                with contextlib.suppress(OSError):
                    os.unlink(tmp)
        raise RuntimeError(f"{self.path}: cannot take the lock (it keeps changing hands)")

    def _handle_existing(self) -> None:
        """The lock file exists: raise ``FolderBusy`` if its holder lives; remove it if it is
        stale (then the caller tries again)."""
        try:
            fd = os.open(self.path, os.O_RDWR)
        except FileNotFoundError:  # released meanwhile
            return
        try:
            holder, live = _holder(fd)
            if live:  # (without flock and on another host, cannot tell: not taken over)
                raise FolderBusy(self.folder, holder)
            pid = holder.get("pid")
            # Stale. Remove it only if the name still points at the file we hold.
            try:
                if os.stat(self.path).st_ino != os.fstat(fd).st_ino:
                    return
            except FileNotFoundError:
                return
            os.unlink(self.path)
            if self.notice:
                self.notice(
                    f"took over the stale lock of PID {pid if pid is not None else '?'} "
                    f"(no longer running) in {self.folder}"
                )
        finally:
            os.close(fd)

    def release(self) -> None:
        """Remove the lock file (if it is still ours) and drop the flock."""
        fd, self._fd = self._fd, None
        if fd is None:
            return
        try:
            with contextlib.suppress(OSError):
                if os.stat(self.path).st_ino == os.fstat(fd).st_ino:
                    os.unlink(self.path)
        finally:
            os.close(fd)
        for folder in self._made:  # a folder the lock made and nothing else used
            with contextlib.suppress(OSError):
                folder.rmdir()
        self._made = []

    @property
    def held(self) -> bool:
        return self._fd is not None


# ----------------------------------------------------------------------------- output folders
RUN_MANIFEST = "run.json"
"""the manifest of an output folder (``simulate``, ``reproduce``, ``tune``, ``league``)"""
MANIFEST_FILES = {RUN_MANIFEST: "league", "campaign.json": "campaign"}
"""the manifests an output folder can hold -> the command of one that names none (the league's
run.json and the campaign's campaign.json, written before manifests named their command)"""
RUNNING, COMPLETE, FAILED, INTERRUPTED = "running", "complete", "failed", "interrupted"
STATUSES = (RUNNING, COMPLETE, FAILED, INTERRUPTED)
"""a run's ``status`` in its manifest: "running" from before its first result file (with no
lock file left, the run died), then "complete", or "failed" / "interrupted" with a ``reason``"""


class ManifestError(ValueError):
    """An output folder's manifest is unreadable or damaged (``path``: what, ``why``: how)."""

    def __init__(self, path: Path, why: str):
        super().__init__(f"{path}: {why}")
        self.path = Path(path)
        self.why = why


@dataclass(frozen=True)
class FolderRecord:
    """What an output folder's manifest says."""

    path: Path
    """the manifest file"""
    command: str
    """the command whose results the folder holds ("simulate", "tune", "campaign", ...)"""
    status: str
    """how its last run ended (``STATUSES``)"""
    doc: dict = field(default_factory=dict)
    """the whole manifest"""

    @property
    def finished(self) -> bool:
        return self.status == COMPLETE

    def describe(self) -> str:
        """E.g. "the results of 'flightctl tune' (run.json: complete)"."""
        return f"the results of 'flightctl {self.command}' ({self.path.name}: {self.status})"


def read_record(folder: str | Path) -> FolderRecord | None:
    """The manifest of output folder ``folder``; None when it holds none. A manifest that cannot
    be read, is not a JSON object, or names no known status is a one-line ``ManifestError``:
    whose results the folder holds cannot be told."""
    folder = Path(folder)
    found = [folder / name for name in MANIFEST_FILES if (folder / name).is_file()]
    if not found:
        return None
    if len(found) > 1:
        raise ManifestError(
            folder,
            f"holds two manifests ({' and '.join(p.name for p in found)}): it cannot be told "
            "which command's results it holds",
        )
    path = found[0]
    try:
        doc = json.loads(path.read_bytes().decode("utf-8"))
    except OSError as exc:
        raise ManifestError(path, f"cannot read this manifest ({exc.strerror})") from None
    except (UnicodeDecodeError, ValueError, RecursionError) as exc:
        why = str(exc).splitlines()[0][:120] if str(exc) else type(exc).__name__
        raise ManifestError(path, f"damaged manifest (not JSON: {why})") from None
    if not isinstance(doc, dict):
        raise ManifestError(path, "damaged manifest (not a JSON object)")
    command = doc.get("command", MANIFEST_FILES[path.name])
    status = doc.get("status")
    if not isinstance(command, str) or not command.strip() or len(command) > 100:
        raise ManifestError(path, f"damaged manifest (command {str(command)[:40]!r})")
    if status not in STATUSES:
        raise ManifestError(
            path,
            f"damaged manifest (status {str(status)[:40]!r}, not one of {', '.join(STATUSES)})",
        )
    return FolderRecord(path, command, status, doc)


def check_folder(folder: str | Path, command: str, replace: bool = False) -> FolderRecord | None:
    """Refuse (one-line ``ValueError``) to write the results of ``command`` into ``folder``
    unless it is new or empty, or holds an earlier run of ``command`` that may be replaced: one
    that did not finish, or (``replace``) any. Returns that earlier run's record (None for a
    new or empty folder). A folder that holds files but no manifest is refused too: they are
    not flightctl's, or their run is unknown."""
    folder = Path(folder)
    if not folder.exists() or is_empty_folder(folder):
        return None
    if not folder.is_dir():
        raise ValueError(f"{folder}: exists and is not a folder")
    rec = read_record(folder)
    if rec is None:
        raise ValueError(
            f"{folder} holds files that no flightctl run recorded as its own (no "
            f"{' or '.join(MANIFEST_FILES)}): name a new or an empty folder"
        )
    if rec.command != command:
        raise ValueError(f"{folder} holds {rec.describe()}: name another output folder")
    if rec.finished and not replace:
        raise ValueError(
            f"{folder} holds a finished 'flightctl {command}' run: name a new folder, or "
            "delete this one to run again"
        )
    return rec


def interrupt_behind(exc: BaseException | None) -> KeyboardInterrupt | None:
    """The interrupt (Ctrl-C, or SIGTERM as the CLI raises it) behind ``exc``, if any: ``exc``
    itself, or one that a C extension returned wrapped in a ``SystemError`` ("... returned a
    result with an exception set")."""
    seen = 0
    while exc is not None and seen < 5:
        if isinstance(exc, KeyboardInterrupt):
            return exc
        if not isinstance(exc, SystemError):
            return None
        exc, seen = exc.__cause__ or exc.__context__, seen + 1
    return None


def _now() -> str:
    return time.strftime("%Y-%m-%dT%H:%M:%S%z")


class OutputFolder:
    """One run of a command writing its results into a folder::

        with OutputFolder(out, "tune") as folder:
            ...                              # the work
            folder.write("report.md", text)  # atomically, recorded in the manifest first

    Entering takes the folder's lock (``FolderLock``: a second writer is a ``FolderBusy``),
    then, under it, refuses a folder that holds another command's results (``check``; by
    default ``check_folder(out, command, replace)``), removes the files of the earlier run it
    replaces, and writes the manifest (``manifest``, run.json by default) with status
    "running" before any result. A normal exit marks it "complete" (``finish`` may add
    fields); ``fail(reason)`` marks a run that ended without its result "failed" and keeps
    what it wrote. An exception marks it "interrupted" (a signal; also when ``stop_requested()``
    says one arrived) or "failed" with the reason; with ``discard`` the files this run wrote
    are removed first, and a folder this run made and left with no result is removed whole.
    ``fields`` are the manifest's own keys (a campaign's fingerprint, ...).
    """

    def __init__(
        self,
        folder: str | Path,
        command: str,
        *,
        replace: bool = False,
        manifest: str = RUN_MANIFEST,
        check: Callable[[], object] | None = None,
        fields: dict | None = None,
        discard: bool = True,
        notice: Callable[[str], None] | None = None,
        stop_requested: Callable[[], bool] | None = None,
        lock_command: str | None = None,
    ):
        self.folder = Path(folder)
        self.command = command
        self.replace = replace
        self.path = self.folder / manifest
        self.check = check
        self.discard = discard
        self.stop_requested = stop_requested
        self.manifest: dict = {"command": command, "status": RUNNING, **(fields or {})}
        imported = plugins.imported()
        if imported:  # the user's modules the run's controllers may come from (--import)
            self.manifest["imports"] = [m.to_dict() for m in imported]
        self.files: list[str] = []
        self._lock = FolderLock(self.folder, command=lock_command or command, notice=notice)
        self._made = not self.folder.exists()

    def __enter__(self) -> OutputFolder:
        self._lock.acquire()
        try:
            if self.check is not None:
                earlier = self.check()
            else:
                earlier = check_folder(self.folder, self.command, self.replace)
            if isinstance(earlier, FolderRecord):
                self._remove(earlier.doc.get("files"))
            self.manifest["started"] = _now()
            self._write_manifest()
        except BaseException:
            self._lock.release()
            raise
        return self

    def __exit__(self, kind, exc, tb) -> None:
        try:
            if exc is not None:
                self._ended(exc)
            elif self.manifest["status"] == RUNNING:
                try:
                    self.finish()
                except BaseException as err:  # the last write failed (a full disk)
                    self._ended(err)
                    raise
        finally:
            self._lock.release()

    def _ended(self, exc: BaseException) -> None:
        """Mark the run, stopped by ``exc``, "interrupted" or "failed" (see the class)."""
        if self.manifest["status"] not in (RUNNING, COMPLETE):
            return  # ``fail`` said how it ended
        stopped = interrupt_behind(exc) is not None or bool(
            self.stop_requested and self.stop_requested()
        )
        if self.discard:
            self._remove(self.files)
            self.files = []
        self.manifest.update(
            status=INTERRUPTED if stopped else FAILED,
            reason="interrupted" if stopped else f"{type(exc).__name__}: {exc}"[:500],
            finished=_now(),
        )
        if self.discard and self._made:
            with contextlib.suppress(OSError):
                self.path.unlink()
            return  # the lock's release removes the folder it made, now empty
        with contextlib.suppress(OSError):  # a full disk: it stays "running"
            self._write_manifest()

    def write(self, name: str, data: bytes | str) -> Path:
        """Write ``folder/name`` (a file name, no sub-folder) atomically; the manifest lists it
        before it exists, so that the run that replaces this one, or this one's failure,
        removes it."""
        if Path(name).name != name or name.startswith("."):
            raise ValueError(f"{name!r}: a file name in the folder expected")
        if name not in self.files:
            self.files.append(name)
            self._write_manifest()
        path = self.folder / name
        write_atomic(path, data)
        return path

    def finish(self, **fields) -> None:
        """Mark the run "complete" (with ``fields``)."""
        self.manifest.update(fields, status=COMPLETE, finished=_now())
        self._write_manifest()

    def fail(self, reason: str, **fields) -> None:
        """Mark a run that ended without its result "failed" with ``reason``; the files it
        wrote (a diagnosis) are kept."""
        self.manifest.update(fields, status=FAILED, reason=reason[:500], finished=_now())
        self._write_manifest()

    def _write_manifest(self) -> None:
        if self.files or "files" in self.manifest:
            self.manifest["files"] = list(self.files)
        write_atomic(self.path, json_text(self.manifest))

    def _remove(self, names) -> None:
        """Remove the listed files of this folder (names only, never a path outside it)."""
        if not isinstance(names, list):
            return
        for name in names:
            if isinstance(name, str) and name and Path(name).name == name and name[0] != ".":
                with contextlib.suppress(OSError):
                    (self.folder / name).unlink()


def json_text(obj, indent: int | None = 2) -> str:
    """``obj`` as a JSON document (and a final newline) that every JSON parser reads: a
    non-finite number becomes ``null`` (``json_safe``); ``allow_nan=False`` is the proof."""
    return json.dumps(json_safe(obj), indent=indent, allow_nan=False) + "\n"


def non_finite_paths(obj, prefix: str = "") -> list[str]:
    """The dotted paths (``lyapunov.d1.radius_sq``, ``rows[3].max``) of the non-finite floats
    in ``obj`` (dicts, lists, tuples, NumPy scalars): what ``json_safe`` turns into null."""
    if isinstance(obj, dict):
        return [
            p
            for k, v in obj.items()
            for p in non_finite_paths(v, f"{prefix}.{k}" if prefix else str(k))
        ]
    if isinstance(obj, (list, tuple)):
        return [p for i, v in enumerate(obj) for p in non_finite_paths(v, f"{prefix}[{i}]")]
    if getattr(obj, "ndim", None) == 0 and hasattr(obj, "item"):
        obj = obj.item()
    if isinstance(obj, float) and not math.isfinite(obj):
        return [prefix]
    return []


def json_safe(obj):
    """``obj`` with what JSON cannot hold made plain: a non-finite float becomes None (JSON has
    no NaN or inf), a NumPy scalar or 0-d array its Python value, a tuple a list, a key a string."""
    if isinstance(obj, dict):
        return {str(k): json_safe(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [json_safe(v) for v in obj]
    if getattr(obj, "ndim", None) == 0 and hasattr(obj, "item"):  # NumPy, without importing it
        return json_safe(obj.item())
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    return obj
