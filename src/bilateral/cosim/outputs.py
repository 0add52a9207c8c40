"""Output files shared safely: checked targets, a lock per output, unique temporary names.

Rules (docs/cosim.md, "Output files"):

- :func:`output_target` resolves a path to the file that will be written and refuses, with one
  line, what must not be replaced: an input of the run (the ``.ssp``, a file in an SSP folder,
  the ``.ssv``, a campaign file), something that is not a regular file (a folder, a device
  node, a FIFO), a read-only file (also for root, who could write it), a missing or read-only
  folder.  A symlink is followed: its *target* is replaced and the link stays.
- :class:`OutputLock` is an exclusive ``fcntl.flock`` on ``.NAME.lock`` next to the output,
  taken without waiting: a second run on the same output is refused at once (the message names
  the holder's pid).  The lock file is removed on release; a run killed with SIGKILL leaves it,
  unlocked (the kernel drops the lock), and the next run takes it over: the pid in it names the
  dead owner, and the new holder removes the temporary files the dead run left next to the
  output (:func:`leftovers`: only a holder of the lock writes them, so none is a live run's).
- :func:`temporary` makes a unique hidden name in the target's folder (``.NAME.XXXXXXXX.part``),
  so that the final :func:`os.replace` is atomic and two runs never share a temporary file.
"""

from __future__ import annotations

import errno
import os
import stat
import tempfile
from pathlib import Path
from typing import Iterable, Optional

from .errors import CosimError

try:
    import fcntl
except ImportError:  # pragma: no cover - not POSIX: no lock
    fcntl = None


def _same(a: Path, b: Path) -> bool:
    try:
        return os.path.samefile(a, b)
    except OSError:
        return os.path.realpath(a) == os.path.realpath(b)


def output_target(path, inputs: Iterable = (), what: str = "output") -> Path:
    """The file that writing ``path`` replaces (a symlink's target), checked; CosimError if it
    must not be written.  ``inputs``: files or folders the run reads."""
    given = Path(path)
    if str(path) == "" or given.name in ("", ".", ".."):
        raise CosimError(f"{what} {str(path)!r}: not a file name")
    target = Path(os.path.realpath(given))
    for inp in inputs:
        if inp is None:
            continue
        inp = Path(inp)
        if inp.is_dir():
            real = Path(os.path.realpath(inp))
            if target == real or real in target.parents:
                raise CosimError(f"{what} {given}: inside the run's input folder {inp}: refused "
                                 "(choose a path outside it)")
        elif inp.exists() and target.exists() and _same(target, inp):
            raise CosimError(f"{what} {given} is an input of this run ({inp}): refused")
    try:
        st = os.stat(target)
    except FileNotFoundError:
        st = None
    except OSError as exc:
        raise CosimError(f"{what} {given}: {exc.strerror}")
    if st is not None:
        if not stat.S_ISREG(st.st_mode):
            raise CosimError(f"{what} {given}: exists and is not a regular file: refused")
        if not (st.st_mode & 0o222) or not os.access(target, os.W_OK):
            raise CosimError(f"{what} {given}: the file is read-only: refused")
    folder = target.parent
    if not folder.is_dir():
        raise CosimError(f"{what} {given}: the folder {folder} does not exist")
    if not os.access(folder, os.W_OK | os.X_OK):
        raise CosimError(f"{what} {given}: the folder {folder} is not writable")
    _name_fits(target, given, what)
    return target


#: bytes the names of an output's companions add to its name: the temporary file
#: ".NAME.XXXXXXXX.arrows" (mkstemp, 8 random characters), the lock ".NAME.lock", the sidecar
#: "NAME.json" -- the longest is 17
COMPANION_BYTES = 17


def _name_fits(target: Path, given, what: str) -> None:
    """CosimError before the run if the file system cannot hold the output's name or its
    companions' (it would fail after the run with ENAMETOOLONG)."""
    try:
        name_max = os.pathconf(target.parent, "PC_NAME_MAX")
    except (OSError, ValueError, AttributeError):  # pragma: no cover - not POSIX
        name_max = 255
    n = len(os.fsencode(target.name))
    if n + COMPANION_BYTES > name_max:
        raise CosimError(f"{what} {str(given)[:60]}...: the file name is {n} bytes; this file system "
                         f"takes {name_max}, and the run's temporary files need {COMPANION_BYTES} more "
                         f"(at most {name_max - COMPANION_BYTES} bytes)")


def temporary(target: Path, suffix: str = ".part") -> Path:
    """A new, unique, hidden file next to ``target`` (created empty), with the mode a plain
    ``open()`` gives (0666 less the umask: mkstemp's 0600 made the sweep's tables private while
    simulate's outputs were 0644)."""
    try:
        fd, name = tempfile.mkstemp(prefix=f".{target.name}.", suffix=suffix, dir=target.parent)
    except OSError as exc:
        raise CosimError(f"{target}: cannot create a temporary file in {target.parent} ({exc.strerror})")
    try:
        mask = os.umask(0o022)
        os.umask(mask)
        os.fchmod(fd, 0o666 & ~mask)
    except (OSError, AttributeError):  # pragma: no cover - not POSIX
        pass
    os.close(fd)
    return Path(name)


#: the suffixes of :func:`temporary` files (results.ResultWriter, the sweep's table and summary)
TEMPORARY_SUFFIXES = (".part", ".arrows", ".json", ".tmp", ".parquet")


def leftovers(target: Path) -> list:
    """The :func:`temporary` files of ``target`` in its folder (``.NAME.XXXXXXXX.part`` ...)."""
    target = Path(target)
    prefix = f".{target.name}."
    out = []
    try:
        names = os.listdir(target.parent)
    except OSError:
        return out
    for n in names:
        if n.startswith(prefix) and any(n.endswith(s) for s in TEMPORARY_SUFFIXES):
            middle = n[len(prefix):].split(".", 1)[0]
            if len(middle) == 8:  # tempfile's random part
                out.append(target.parent / n)
    return sorted(out)


def pid_alive(pid: int) -> bool:
    """Whether a process ``pid`` exists on this machine."""
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except OSError:  # someone else's (EPERM): alive
        return True
    return True


OWNER_FILE = ".owner"  # in an OwnedFolder: locked by the owning process while it lives


def _plain(path: str) -> bool:
    """Only characters every FMU's URI handling takes (pythonfmu 0.7 decodes no percent-encoding:
    a resource URI with a non-ASCII character, '%' or '#' makes its fmi2Instantiate crash)."""
    import re

    return re.fullmatch(r"[A-Za-z0-9/._+\-]*", os.path.realpath(path)) is not None


def plain_temp_dir() -> str:
    """The temporary folder to unpack FMUs in: ``tempfile.gettempdir()`` if its path is plain
    (:func:`_plain`), else the first plain, writable one of /tmp, /var/tmp and the current folder;
    CosimError if there is none."""
    here = tempfile.gettempdir()
    if _plain(here):
        return here
    for alt in ("/tmp", "/var/tmp", os.getcwd()):
        if os.path.isdir(alt) and os.access(alt, os.W_OK | os.X_OK) and _plain(alt):
            return alt
    raise CosimError(f"the temporary folder {here} has characters (non-ASCII, '%', '#', spaces, ...) that "
                     "pythonfmu FMUs cannot take in their resource URI, and /tmp is not writable: set "
                     "TMPDIR to a folder with a plain path")


class OwnedFolder:
    """A new folder ``PREFIX-PID-XXXXXXXX`` in ``dir`` (default the temporary directory) for what
    one process unpacks, with a file ``.owner`` in it that the process holds an exclusive
    ``fcntl.flock`` on until :meth:`remove` or its end.  The kernel drops the lock when the process
    dies, also by SIGKILL, so a later run can tell a dead owner's folder from a live one's
    (:func:`remove_dead_pid_folders`) even when the pid in the name has been reused."""

    def __init__(self, prefix: str, dir=None):
        self.path = Path(tempfile.mkdtemp(prefix=f"{prefix}-{os.getpid()}-", dir=dir))
        self._fd: Optional[int] = None
        if fcntl is not None:
            fd, name = tempfile.mkstemp(prefix=OWNER_FILE + "-", dir=self.path)
            fcntl.flock(fd, fcntl.LOCK_EX)
            os.rename(name, self.path / OWNER_FILE)  # locked before it has the name a cleaner opens
            self._fd = fd

    def remove(self) -> None:
        """Remove the folder and everything in it; then release the lock."""
        import shutil

        shutil.rmtree(self.path, ignore_errors=True)
        if self._fd is not None:
            os.close(self._fd)
            self._fd = None

    def __enter__(self) -> "OwnedFolder":
        return self

    def __exit__(self, *exc) -> None:
        self.remove()


def _owner_gone(folder: Path, pid: int) -> bool:
    """Whether the process that made ``folder`` (an :class:`OwnedFolder`) has ended."""
    if fcntl is None:  # pragma: no cover - no lock to ask
        return not pid_alive(pid)
    try:
        fd = os.open(folder / OWNER_FILE, os.O_RDONLY)
    except FileNotFoundError:  # the owner is between mkdtemp and the rename, or it is an old folder
        return not pid_alive(pid)
    except OSError:
        return False
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError:  # held: its owner lives
        return False
    finally:
        os.close(fd)
    return True


def remove_dead_pid_folders(prefix: str, folder=None) -> list:
    """Remove the :class:`OwnedFolder` folders of ``prefix`` whose owner is gone (in ``folder``,
    default the temporary directory); returns what was removed."""
    import re
    import shutil

    root = Path(folder or tempfile.gettempdir())
    pat = re.compile(re.escape(prefix) + r"-(\d+)-\w+")
    gone = []
    try:
        entries = list(root.glob(f"{prefix}-*-*"))
    except OSError:  # pragma: no cover
        return gone
    for d in entries:
        m = pat.fullmatch(d.name)
        if m and d.is_dir() and _owner_gone(d, int(m.group(1))):
            shutil.rmtree(d, ignore_errors=True)
            gone.append(d)
    return gone


class TemporariesIn:
    """``with TemporariesIn(folder):`` new temporary files and folders (``tempfile``'s) go into
    ``folder`` -- e.g. the FMUs :func:`bilateral.cosim.load_system` extracts -- so that one
    :class:`OwnedFolder` holds everything a run unpacks."""

    def __init__(self, folder):
        self.folder = str(folder)

    def __enter__(self):
        self.saved, tempfile.tempdir = tempfile.tempdir, self.folder
        return self

    def __exit__(self, *exc):
        tempfile.tempdir = self.saved


def remove(path: Optional[Path]) -> None:
    """Remove a file if it is there (no error)."""
    if path is None:
        return
    try:
        os.unlink(path)
    except FileNotFoundError:
        pass
    except OSError:  # pragma: no cover
        pass


class OutputLock:
    """An exclusive lock on an output, held from before the run until its files are in place.

    ``OutputLock(target)`` raises CosimError at once when another process holds it.  Once held,
    a lock file left by a run that died (SIGKILL, power cut) is taken over: ``dead_pid`` is the
    pid it named, and the temporary files of ``target`` and of ``related`` outputs (the dead
    run's, :func:`leftovers`) are removed: ``removed`` lists them.
    """

    def __init__(self, target: Path, what: str = "output", related: Iterable = ()):
        self.path = target.with_name(f".{target.name}.lock")
        self.fd: Optional[int] = None
        self.dead_pid: Optional[int] = None
        self.removed: list = []
        if fcntl is None:  # pragma: no cover
            return
        while True:
            try:
                fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o644)
            except OSError as exc:
                raise CosimError(f"{what} {target}: cannot create its lock file {self.path} ({exc.strerror})")
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except OSError as exc:
                holder = ""
                try:
                    holder = os.pread(fd, 64, 0).decode("ascii", "replace").strip()
                except OSError:  # pragma: no cover
                    pass
                os.close(fd)
                if exc.errno in (errno.EWOULDBLOCK, errno.EAGAIN, errno.EACCES):
                    who = f" (pid {holder})" if holder.isdigit() else ""
                    raise CosimError(f"{what} {target} is being written by another run{who}: refused "
                                     "(wait for it, or choose another path)")
                raise CosimError(f"{what} {target}: cannot lock {self.path} ({exc.strerror})")
            # a run that finished unlinks its lock file: the one locked must still be the one there
            try:
                same = os.fstat(fd).st_ino == os.stat(self.path).st_ino
            except FileNotFoundError:
                same = False
            if same:
                break
            os.close(fd)
        self.fd = fd
        try:
            before = os.pread(fd, 64, 0).decode("ascii", "replace").strip()
        except OSError:  # pragma: no cover
            before = ""
        if before.isdigit() and int(before) != os.getpid():  # its owner died holding it
            self.dead_pid = int(before)
        os.ftruncate(fd, 0)
        os.write(fd, f"{os.getpid()}\n".encode("ascii"))
        for t in [target, *related]:  # held: every temporary file of these is a dead run's
            for p in leftovers(Path(t)):
                remove(p)
                self.removed.append(p)

    def release(self) -> None:
        if self.fd is None:
            return
        remove(self.path)  # while still locked: a waiting run then finds another inode and retries
        os.close(self.fd)
        self.fd = None

    def __enter__(self) -> "OutputLock":
        return self

    def __exit__(self, *exc) -> None:
        self.release()
