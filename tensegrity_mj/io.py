"""Atomic output: a file is either complete or absent, never half-written."""

from __future__ import annotations

import contextlib
import os
import tempfile
from pathlib import Path

from .errors import TensegrityError


def check_writable(path: str | os.PathLike) -> Path:
    """Resolve ``path`` for writing (parents created) or raise a one-line error naming it."""
    p = Path(path)
    if p.exists() and p.is_dir():
        raise TensegrityError(f"output path {str(p)!r} is a directory, expected a file name")
    try:
        p.parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise TensegrityError(f"cannot create the folder for output {str(p)!r}: {exc.strerror}") from None
    if not os.access(p.parent, os.W_OK):
        raise TensegrityError(f"output folder {str(p.parent)!r} is not writable")
    return p


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike):
    """Yield a temporary path beside ``path``; on success rename it onto ``path``, else delete it."""
    p = check_writable(path)
    fd, tmp = tempfile.mkstemp(prefix=f".{p.name}.", suffix=".tmp" + p.suffix, dir=p.parent)
    os.close(fd)
    # mkstemp makes the file private (0600); give it the permissions open() would (0666 & ~umask)
    umask = os.umask(0)
    os.umask(umask)
    os.chmod(tmp, 0o666 & ~umask)
    try:
        yield Path(tmp)
        os.replace(tmp, p)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        raise


def write_text_atomic(path: str | os.PathLike, text: str) -> Path:
    with atomic_path(path) as tmp:
        tmp.write_text(text)
    return Path(path)


def save_figure(fig, path, *, design=None, dpi: int = 120, command=None):
    """Write a :class:`matplotlib.figure.Figure` as PNG atomically, with provenance (``design``,
    ``command``) in its text chunks. The figure is a plain ``Figure`` (no pyplot state to close)."""
    from .provenance import png_metadata

    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=dpi, format="png", metadata=png_metadata(design, command))
    return path
