"""Atomic file writes: a reader never sees a half-written file, and a writer that fails
leaves no file behind (and the old file, if any, as it was).

The data go to a temporary file in the destination's folder (so the rename stays on one file
system), which then replaces the destination with ``os.replace``.
"""

from __future__ import annotations

import contextlib
import os
import uuid
from collections.abc import Iterator
from pathlib import Path
from typing import IO


@contextlib.contextmanager
def atomic_path(path) -> Iterator[Path]:
    """A temporary path to write to, moved onto ``path`` when the block ends without error.

    For writers that take a file name (matplotlib's ``savefig``, sqlite, ...). The temporary
    name keeps the suffix of ``path``, so writers that choose a format by suffix still do.
    On an exception, the temporary file is removed and ``path`` is left untouched.

    Parameters
    ----------
    path : str or os.PathLike, the destination (its folder must exist)

    Yields
    ------
    pathlib.Path, the temporary file (created empty)
    """
    path = Path(path)
    # Not tempfile.mkstemp: its 0600 mode would survive the rename; this one follows the umask.
    tmp = path.with_name(f".{path.name}.{os.getpid()}-{uuid.uuid4().hex[:12]}.tmp{path.suffix}")
    os.close(os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666))
    try:
        yield tmp
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


@contextlib.contextmanager
def atomic_open(path, mode: str = "w", encoding: str | None = "utf-8") -> Iterator[IO]:
    """An open file whose contents replace ``path`` when the block ends without error.

    For writers that take a stream (``yaml.safe_dump``, ``json.dump``, ``csv.writer``).

    Parameters
    ----------
    path : str or os.PathLike
    mode : "w" (text) or "wb" (bytes)
    encoding : text encoding, ignored for "wb"

    Yields
    ------
    a file object open for writing
    """
    if mode not in ("w", "wb"):
        raise ValueError(f"mode must be 'w' or 'wb', got {mode!r}")
    with atomic_path(path) as tmp:
        with open(tmp, mode, encoding=None if mode == "wb" else encoding,
                  newline=None if mode == "wb" else "") as f:
            yield f
            f.flush()
            os.fsync(f.fileno())


def write_text_atomic(path, text: str, encoding: str = "utf-8") -> None:
    """Write ``text`` to ``path`` atomically (see the module docstring)."""
    with atomic_open(path, "w", encoding=encoding) as f:
        f.write(text)


def write_bytes_atomic(path, data: bytes) -> None:
    """Write ``data`` to ``path`` atomically (see the module docstring)."""
    with atomic_open(path, "wb") as f:
        f.write(data)


def read_text(path, error: type[Exception], what: str = "the file") -> str:
    """The text of ``path``, or ``error("<path>: cannot read <what>: <reason>")``.

    Parameters
    ----------
    path : str or os.PathLike
    error : the exception type to raise (a ``TentacleError`` subclass)
    what : how the message names the file ("the config", "scene file", ...)
    """
    path = Path(path)
    try:
        return path.read_text(encoding="utf-8")
    except UnicodeDecodeError:
        raise error(f"{path}: not a text file") from None
    except OSError as exc:
        raise error(f"{path}: cannot read {what}: {exc.strerror or exc}") from None


def read_yaml(path, error: type[Exception], what: str = "the file") -> tuple[str, object]:
    """The text of a YAML file and what ``yaml.safe_load`` makes of it.

    Raises ``error`` naming the file when it cannot be read or is not valid YAML.
    """
    import yaml

    text = read_text(path, error, what)
    try:
        return text, yaml.safe_load(text)
    except yaml.YAMLError as exc:
        raise error(f"{path}: not valid YAML: {exc}") from None
