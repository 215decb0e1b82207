"""Output files: atomic (complete or absent, never half-written) and refused early when they cannot
be written.

Whether a folder takes a new file is found out by trying (``os.access`` answers yes to root
for a read-only or virtual folder such as ``/proc``), and any :class:`OSError` of a writer
becomes a one-line :class:`~tensegrity_mj.errors.TensegrityError` naming the path.

A command that runs for a while reserves its outputs first (:func:`reserve_output` or
:func:`reserved`): the temporary file is created beside the destination before the run and
renamed onto it when the output is written, so an unwritable destination is reported before
any work is done. Every writer here takes a path or a :class:`Reservation`.

The temporary files go on the way out of their ``with`` blocks, on an error and on Ctrl-C
(KeyboardInterrupt) alike; :func:`sigterm_as_interrupt` makes SIGTERM take the same way (the
CLI runs every command inside it), instead of ending the process where it stands.
"""

from __future__ import annotations

import contextlib
import os
import secrets
import signal
import threading
from pathlib import Path

from .errors import TensegrityError


def _refused(path, exc: OSError, doing: str = "write") -> TensegrityError:
    reason = exc.strerror or type(exc).__name__
    return TensegrityError(f"cannot {doing} output {str(path)!r}: {reason}")


def _prepare(path: str | os.PathLike) -> tuple[Path, list[Path]]:
    """``path`` as a Path, with its parent folders created (returned, deepest first); refuses a
    directory."""
    p = Path(path)
    if p.is_dir():
        raise TensegrityError(f"output path {str(p)!r} is a directory, expected a file name")
    missing = [d for d in p.parents if not d.exists()]
    try:
        p.parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise TensegrityError(
            f"cannot create the folder for output {str(p)!r}: {exc.strerror}"
        ) from None
    return p, missing


_TEMP_ATTEMPTS = 100  #: random names tried before giving up (a clash is a 1-in-2³² event)


def _temp_beside(p: Path) -> Path:
    """A new empty file ``.NAME.XXXXXXXX.tmpSUFFIX`` beside ``p``, created as ``open()`` creates
    one.

    ``os.open(O_CREAT | O_EXCL, 0o666)``: the system applies the process umask (and a folder's
    default ACL) itself, so the file gets the permissions ``open()`` would give it, and the umask
    is never read — reading it means setting it, which races with other threads creating files.
    (``tempfile.mkstemp`` makes the file private, 0600, and a chmod afterwards needs the umask.)
    """
    flags = os.O_WRONLY | os.O_CREAT | os.O_EXCL | getattr(os, "O_CLOEXEC", 0)
    for _ in range(_TEMP_ATTEMPTS):
        tmp = p.parent / f".{p.name}.{secrets.token_hex(4)}.tmp{p.suffix}"
        try:
            os.close(os.open(tmp, flags, 0o666))
        except FileExistsError:
            continue
        except OSError as exc:
            raise TensegrityError(
                f"cannot write output {str(p)!r}: its folder does not take a new file "
                f"({exc.strerror or type(exc).__name__})"
            ) from None
        return tmp
    raise TensegrityError(
        f"cannot write output {str(p)!r}: {_TEMP_ATTEMPTS} temporary names beside it are all taken"
    )


class Reservation:
    """A temporary file created beside ``destination`` now, renamed onto it by :meth:`commit`.

    Behaves as the destination path (``os.fspath``, ``str``); pass it to any writer of this
    package in place of the path. :meth:`discard` (or leaving :func:`reserved`) deletes the
    temporary file if it was never committed.
    """

    def __init__(self, destination: str | os.PathLike):
        self.destination, self._made = _prepare(destination)
        try:
            self.temp = _temp_beside(self.destination)
        except TensegrityError:
            self._remove_made_folders()
            raise
        self.committed = False

    def __fspath__(self) -> str:
        return str(self.destination)

    def __str__(self) -> str:
        return str(self.destination)

    def __repr__(self) -> str:
        return f"Reservation({str(self.destination)!r})"

    def commit(self) -> Path:
        try:
            os.replace(self.temp, self.destination)
        except OSError as exc:
            raise _refused(self.destination, exc) from None
        self.committed = True
        return self.destination

    def discard(self) -> None:
        """Delete the temporary file, and the folders made for it if they are empty, unless
        committed."""
        if not self.committed:
            with contextlib.suppress(FileNotFoundError):
                os.unlink(self.temp)
            self._remove_made_folders()

    def _remove_made_folders(self) -> None:
        for folder in self._made:  # deepest first; one that holds anything stays
            try:
                folder.rmdir()
            except OSError:
                break

    def __enter__(self) -> Reservation:
        return self

    def __exit__(self, *exc) -> None:
        self.discard()


def reserve_output(path: str | os.PathLike) -> Reservation:
    """Create the temporary file of output ``path`` now (a one-line error if the folder refuses
    it)."""
    return Reservation(path)


@contextlib.contextmanager
def reserved(*paths):
    """Reserve every output in ``paths``; yields the :class:`Reservation` objects (a tuple) and,
    on leaving, deletes the temporary files of those that were not written."""
    with contextlib.ExitStack() as stack:
        yield tuple(stack.enter_context(Reservation(p)) for p in paths)


def check_writable(path: str | os.PathLike) -> Path:
    """Resolve ``path`` for writing (parents created) and try a new file in its folder, or raise a
    one-line error naming it. For outputs whose final paths are known only later; prefer
    :func:`reserve_output`, which keeps the file it made."""
    with Reservation(path) as probe:
        return probe.destination


@contextlib.contextmanager
def atomic_path(path):
    """Yield a temporary path beside ``path`` (or the :class:`Reservation`'s own); on success rename
    it onto the destination, else delete it. Any OSError becomes a one-line TensegrityError."""
    own = not isinstance(path, Reservation)
    res = Reservation(path) if own else path
    try:
        yield res.temp
        res.commit()
    except OSError as exc:
        raise _refused(res.destination, exc) from None
    finally:
        if own:
            res.discard()


def write_text_atomic(path, text: str) -> Path:
    with atomic_path(path) as tmp:
        tmp.write_text(text)
    return Path(path)


def write_bytes_atomic(path, data: bytes) -> Path:
    with atomic_path(path) as tmp:
        tmp.write_bytes(data)
    return Path(path)


def save_figure(fig, path, *, design=None, dpi: int = 120, command=None):
    """Write a :class:`matplotlib.figure.Figure` as PNG atomically, with provenance (``design``,
    ``command``) in its text chunks. The figure is a plain ``Figure`` (no pyplot state to close)."""
    from .provenance import png_metadata

    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=dpi, format="png", metadata=png_metadata(design, command))
    return Path(path)


class Terminated(KeyboardInterrupt):
    """SIGTERM, raised wherever the process is when it arrives (see
    :func:`sigterm_as_interrupt`)."""


@contextlib.contextmanager
def sigterm_as_interrupt():
    """While inside, SIGTERM raises :class:`Terminated` (a KeyboardInterrupt) instead of ending the
    process at once, so ``with`` blocks unwind and temporary files are removed as for Ctrl-C; the
    previous handler is restored on leaving. Outside the main thread (where Python cannot take
    signals) it does nothing."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def raise_terminated(signum, frame):
        raise Terminated(f"terminated by signal {signum} (SIGTERM)")

    previous = signal.signal(signal.SIGTERM, raise_terminated)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)
