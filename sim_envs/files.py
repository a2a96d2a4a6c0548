"""Output files that are never half-written, and one writer per output.

``write_atomically`` writes through a hidden temporary file beside the target (``.tmp-<name>-…``, ignored by git),
then renames it, with the permissions a plain ``open`` would give. ``OutputLock`` holds an exclusive advisory lock
(flock) on ``<output>.lock`` for a whole run and names its holder, so a second run on one output refuses at once.
``check_free_space`` refuses a run whose folder has less room than one unit of its work needs. ``is_disk_full``
tells a full disk (ENOSPC, also inside h5py's messages) from other I/O errors.
"""
from __future__ import annotations

import errno
import os
import shutil
import tempfile

TEMPORARY_PREFIX = ".tmp-"  # write_atomically's temporary files; .gitignore names the same prefix


def write_atomically(path: str, write) -> None:
    """Write through a temporary file beside ``path``, then rename: a reader never sees a half-written file.
    The file gets the permissions a plain ``open`` would give it (mkstemp's are owner-only). The temporary file is
    hidden and named after ``path`` (``.tmp-<name>-…``, ignored by git), so one a kill leaves behind is neither
    mistaken for a result nor committed with one."""
    directory, name = os.path.split(os.path.abspath(path))
    fd, tmp = tempfile.mkstemp(dir=directory, prefix=f"{TEMPORARY_PREFIX}{name}-", suffix=os.path.splitext(path)[1])
    os.close(fd)
    try:
        write(tmp)
        replace_with_default_mode(tmp, path)
    except BaseException:
        os.unlink(tmp)
        raise


def replace_with_default_mode(tmp: str, path: str) -> None:
    """Rename ``tmp`` onto ``path`` with the permissions a plain ``open`` gives (mkstemp's are owner-only: 0600)."""
    umask = os.umask(0)
    os.umask(umask)
    os.chmod(tmp, 0o666 & ~umask)
    os.replace(tmp, path)


def write_text_atomically(path: str, text: str) -> None:
    """``write_atomically`` for a text file."""
    def write(tmp: str) -> None:
        with open(tmp, "w") as f:
            f.write(text)
    write_atomically(path, write)


class OutputLock:
    """An advisory lock on ``<output>.lock``, held from ``__enter__`` to ``__exit__``: exclusive, or ``shared`` among
    cooperating holders (which all name themselves ``holder``). A conflicting holder makes ``__enter__`` raise
    ``error_type`` at once, naming what the lock file says of its holder (pid and host) and what to do."""

    def __init__(self, output: str, program: str, advice: str, error_type: type[Exception] = RuntimeError,
                 shared: bool = False, holder: str = ""):
        self.path, self.handle = output + ".lock", None
        self.output, self.program, self.advice, self.error_type = output, program, advice, error_type
        self.shared, self.holder = shared, holder

    def __enter__(self) -> "OutputLock":
        import fcntl
        import socket

        handle = open(self.path, "a+")
        try:
            fcntl.flock(handle, (fcntl.LOCK_SH if self.shared else fcntl.LOCK_EX) | fcntl.LOCK_NB)
        except BlockingIOError:
            handle.seek(0)
            holder = handle.read().strip() or "unknown"
            handle.close()
            raise self.error_type(f"{self.output} is being written by another {self.program} ({holder}); "
                                  f"{self.advice}") from None
        handle.seek(0)
        handle.truncate()
        handle.write((self.holder or f"pid {os.getpid()} on {socket.gethostname()}") + "\n")
        handle.flush()
        self.handle = handle
        return self

    def __exit__(self, *exc) -> None:
        if self.handle is not None:
            self.handle.close()  # releases the lock; the file stays (removing it would race a newcomer)
            self.handle = None


def free_bytes(folder: str) -> int:
    return shutil.disk_usage(folder).free


def human_bytes(count: float) -> str:
    """1.5 MB, 320 KB, 12 bytes."""
    if count >= 2**20:
        return f"{count / 2**20:.1f} MB"
    return f"{count / 2**10:.0f} KB" if count >= 2**10 else f"{int(count)} bytes"


def check_free_space(folder: str, needed: int, what: str, field: str = "out") -> None:
    """ValueError naming ``field`` when ``folder`` has less than ``needed`` bytes free (for ``what``)."""
    free = free_bytes(folder)
    if free < needed:
        raise ValueError(f"{field}: {folder} has {human_bytes(free)} free; {what} needs about {human_bytes(needed)}")


def is_disk_full(error: BaseException) -> bool:
    """ENOSPC (or EDQUOT, a quota), also where h5py reports it only in its message."""
    if isinstance(error, OSError) and error.errno in (errno.ENOSPC, errno.EDQUOT):
        return True
    return "No space left on device" in str(error) or "Disk quota exceeded" in str(error)
