"""One command at a time per output folder: ``DIR/.coopsim.lock`` while ``coopsim sweep`` or ``coopsim paper``
writes into ``DIR``.

The lock file is created with ``O_CREAT | O_EXCL`` and holds the owner's pid, host, command and start time (JSON);
the owner also holds an exclusive ``flock`` on it for as long as it runs. A second command on the same folder finds
the file, cannot take the ``flock`` and refuses, naming the process that holds the folder (:class:`OutputLocked`,
exit 2); a folder this process cannot write into (read-only, no permission) is refused the same way, before the
lock is tried, naming the folder (:class:`OutputNotWritable`, exit 2). A lock file whose ``flock`` is free was left
by a process that is gone (killed, SIGKILL included: the kernel drops its ``flock`` with it): the next command takes
it over and says whose it was. The ``flock``, not the pid, decides whether the owner is alive, so a recycled pid is
never mistaken for the owner; where the file system has no ``flock`` (some network mounts), the pid decides, on the
same host only.
The lock file appears whole: it is written and ``flock``-ed under a private name, then hard-linked to its place
(atomic, refused if the name exists), so a second command never reads an empty holder. Ctrl-C while the lock is
taken or released is deferred to the end of that step (and then raised as usual), so it never leaves a lock behind.
"""

from __future__ import annotations

import contextlib
import errno
import fcntl
import json
import os
import signal
import socket
import threading
import time
from collections.abc import Callable, Iterator
from pathlib import Path

from coopsim.errors import ConfigError
from experiments.arguments import describe_os_error, find_write_problem

LOCK_NAME = ".coopsim.lock"


class OutputLocked(ConfigError):
    """Another live process writes into the output folder."""


class OutputNotWritable(OutputLocked):
    """The output folder cannot be made or written into (read-only, no permission, a file in the way). A kind of
    :class:`OutputLocked`: the folder cannot be taken, and every command that refuses a held folder with exit 2
    refuses this one the same way."""


def _describe(holder: dict) -> str:
    started = holder.get("started")
    since = time.strftime("%Y-%m-%d %H:%M:%S", time.localtime(started)) if isinstance(started, int | float) else "?"
    return (f"pid {holder.get('pid', '?')} on {holder.get('host', '?')} ({holder.get('command', '?')}, since "
            f"{since})")


def _read_holder(fd: int) -> dict:
    try:
        text = os.pread(fd, 65536, 0).decode("utf-8", "replace")
        holder = json.loads(text) if text.strip() else {}
    except (OSError, ValueError):
        return {}
    return holder if isinstance(holder, dict) else {}


def _pid_alive(pid) -> bool:
    if not isinstance(pid, int) or pid <= 0:
        return False
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # someone else's process: alive
        return True
    return True


def _try_flock(fd: int) -> bool | None:
    """True: taken; False: another process holds it; None: this file system has no flock."""
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        return False
    except OSError as exc:
        if exc.errno in (errno.ENOLCK, errno.EOPNOTSUPP, errno.ENOSYS, errno.EINVAL):
            return None
        raise
    return True


def _defer_sigint() -> Callable[[], None]:
    """Hold Ctrl-C back until the returned function is called (idempotent), which restores the handler and then
    delivers a SIGINT that came in between (``KeyboardInterrupt`` under Python's default handler)."""
    if threading.current_thread() is not threading.main_thread():
        return lambda: None  # signals are handled in the main thread only
    pending: list[int] = []
    old = signal.signal(signal.SIGINT, lambda signum, _frame: pending.append(signum))
    done = False

    def restore() -> None:
        nonlocal done
        if done:
            return
        done = True
        signal.signal(signal.SIGINT, old)
        if pending:
            if callable(old):
                old(signal.SIGINT, None)
            elif old == signal.SIG_DFL:
                os.kill(os.getpid(), signal.SIGINT)

    return restore


def _create_whole(path: Path, me: dict) -> tuple[int, bool] | None:
    """Create ``path`` holding ``me`` (JSON) and ``flock``-ed by us, in one atomic step: (fd, True); None if it
    exists. Where the file system has no hard links, ``O_EXCL`` creation then writing: (fd, False)."""
    tmp = path.with_name(f"{path.name}.{os.getpid()}.{threading.get_ident()}.new")
    fd = os.open(tmp, os.O_RDWR | os.O_CREAT | os.O_TRUNC, 0o644)
    try:
        os.pwrite(fd, json.dumps(me).encode(), 0)
        os.fsync(fd)
        _try_flock(fd)  # a private new file: taken, or no flock on this file system
        try:
            os.link(tmp, path)
        except FileExistsError:
            os.close(fd)
            return None
        except OSError as exc:
            if exc.errno not in (errno.EPERM, errno.EOPNOTSUPP, errno.ENOSYS, errno.EXDEV, errno.EMLINK):
                raise
            os.close(fd)
            try:
                fd = os.open(path, os.O_RDWR | os.O_CREAT | os.O_EXCL, 0o644)
            except FileExistsError:
                return None
            _try_flock(fd)
            return fd, False
        return fd, True
    except BaseException:
        with contextlib.suppress(OSError):
            os.close(fd)
        raise
    finally:
        with contextlib.suppress(OSError):
            os.unlink(tmp)


def _acquire(path: Path, out: Path, me: dict, flag: str) -> tuple[int, dict | None]:
    """Take ``path``: (fd, None) for a lock created now, (fd, holder) for a stale one taken over;
    :class:`OutputLocked` naming the holder if its owner lives."""
    for _ in range(10):  # a retry only when the file changed under us (removed or replaced between open and lock)
        made = _create_whole(path, me)
        if made is not None:
            fd, whole = made
            if not whole:
                os.pwrite(fd, json.dumps(me).encode(), 0)
                os.fsync(fd)
            return fd, None
        try:
            fd = os.open(path, os.O_RDWR)
        except FileNotFoundError:
            continue  # its owner just removed it
        taken = _try_flock(fd)
        holder = _read_holder(fd)
        if taken is False or (taken is None and (
                holder.get("host") != me["host"] or _pid_alive(holder.get("pid")))):
            os.close(fd)
            raise OutputLocked(f"{flag} {out}: another coopsim command writes into this folder: {_describe(holder)}; "
                               f"wait for it to end, or give another {flag} (lock file {path})")
        try:
            same = os.stat(path).st_ino == os.fstat(fd).st_ino
        except FileNotFoundError:
            same = False
        if not same:  # the owner removed the file between our open and our lock: start again
            os.close(fd)
            continue
        os.ftruncate(fd, 0)
        os.pwrite(fd, json.dumps(me).encode(), 0)
        os.fsync(fd)
        return fd, holder
    raise OutputLocked(f"{flag} {out}: the lock file {path} keeps changing; another command is starting there")


@contextlib.contextmanager
def hold_output_lock(out: Path, command: str, log: Callable[[str], None] = lambda _m: None,
                     flag: str = "--out") -> Iterator[Path]:
    """Hold ``out``'s lock (creating ``out``) for the block; :class:`OutputLocked` naming the holder if another live
    process has it, :class:`OutputNotWritable` naming ``out`` if this process cannot write into it; a stale lock is
    taken over with a message in ``log``. The lock file is removed on exit, Ctrl-C included (one that comes while the
    lock is taken or removed is raised once that step is done)."""
    out = Path(out)
    path = out / LOCK_NAME
    me = {"pid": os.getpid(), "host": socket.gethostname(), "command": command, "started": time.time()}
    restore = _defer_sigint()
    try:
        problem = find_write_problem(out)
        if problem is not None:
            advice = "; choose a writable directory" if problem.startswith("cannot write into") else ""
            raise OutputNotWritable(f"{flag} {out}: {problem}{advice}")
        created = not out.exists()
        try:
            out.mkdir(parents=True, exist_ok=True)
            fd, stale = _acquire(path, out, me, flag)
        except OSError as exc:  # the folder turned read-only, or refuses links and O_EXCL files
            if created:
                with contextlib.suppress(OSError):
                    out.rmdir()
            raise OutputNotWritable(f"{flag} {out}: cannot create the lock file {path} "
                                    f"({describe_os_error(exc)}); choose a writable directory") from exc
        except BaseException:
            if created:
                with contextlib.suppress(OSError):
                    out.rmdir()
            raise
    except BaseException:
        restore()
        raise
    try:
        restore()  # a Ctrl-C that came while the lock was taken is raised here, inside the block that releases it
        if stale is not None:
            log(f"{flag} {out}: took over the lock left by {_describe(stale)}, which no longer runs")
        yield path
    finally:
        restore = _defer_sigint()
        try:
            with contextlib.suppress(OSError):
                os.unlink(path)  # while still holding the flock: the next command creates a fresh file
            os.close(fd)
            if created:  # a command that stopped before writing anything leaves no empty folder behind
                with contextlib.suppress(OSError):
                    out.rmdir()
        finally:
            restore()
