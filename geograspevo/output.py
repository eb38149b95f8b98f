"""Writing results: JSON (atomic, no NaN) and the JSON Schema shipped with the package."""

from __future__ import annotations

import json
import os
import tempfile
from importlib import resources
from pathlib import Path
from typing import Any

from .errors import InputError

__all__ = ["dumps", "write_atomic", "schema", "validate"]


def dumps(data: dict[str, Any]) -> str:
    """Deterministic JSON text (sorted as built, 2-space indent); NaN/inf are an error."""
    return json.dumps(data, indent=2, allow_nan=False) + "\n"


_STREAMS = {"/dev/stdout": 1, "/dev/stderr": 2}


def stream_fd(path: str | Path) -> int | None:
    """The file descriptor a path names in this process (``/dev/stdout``, ``/dev/stderr``,
    ``/dev/fd/N``, ``/proc/self/fd/N``), or None."""
    text = str(path)
    if text in _STREAMS:
        return _STREAMS[text]
    for prefix in ("/dev/fd/", "/proc/self/fd/"):
        if text.startswith(prefix) and text[len(prefix):].isdigit():
            return int(text[len(prefix):])
    return None


def write_atomic(path: str | Path, payload: bytes | str) -> Path:
    """Write ``payload`` to ``path`` through a temporary file in the same folder and a rename.

    Either the whole file appears or none: a crash or error leaves no partial output. A symbolic
    link is followed (its target is replaced, the link kept). The process's own streams
    (``/dev/stdout``, ``/dev/stderr``, ``/dev/fd/N``) are written to as they are, redirected or
    not; a path that is neither a regular file nor a folder (``/dev/null``, a named pipe) is
    written into, not replaced.

    Raises
    ------
    InputError
        The folder does not exist or is not writable.
    """
    given = path = Path(path)
    data = payload.encode("utf-8") if isinstance(payload, str) else payload
    fd = stream_fd(given)
    if fd is not None:
        try:
            view = memoryview(data)
            while view:
                view = view[os.write(fd, view):]
        except OSError as err:
            raise InputError(f"cannot write: {err.strerror}", source=str(given)) from None
        return given
    if path.exists() and not path.is_file() and not path.is_dir():  # a device or a pipe (links followed): no rename onto it
        try:
            with open(path, "wb") as fh:
                fh.write(data)
        except OSError as err:
            raise InputError(f"cannot write: {err.strerror}", source=str(given)) from None
        return given
    if path.is_symlink():
        path = Path(os.path.realpath(path))
    folder = path.parent if str(path.parent) else Path(".")
    if not folder.is_dir():
        raise InputError("output folder does not exist", source=str(path))
    if path.is_dir():
        raise InputError("output path is a directory", source=str(path))
    try:
        fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=folder)
    except OSError as err:
        raise InputError(f"cannot write here: {err.strerror}", source=str(path)) from None
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
        os.chmod(tmp, 0o644)
        os.replace(tmp, path)
    except OSError as err:
        try:
            os.unlink(tmp)
        except OSError:
            pass
        raise InputError(f"cannot write: {err.strerror}", source=str(path)) from None
    except BaseException:
        try:
            os.unlink(tmp)
        except OSError:
            pass
        raise
    return path


def schema() -> dict[str, Any]:
    """The result JSON Schema (draft 2020-12) shipped in ``geograspevo/schema``."""
    text = resources.files("geograspevo.schema").joinpath("result.schema.json").read_text(encoding="utf-8")
    return json.loads(text)


def validate(data: dict[str, Any]) -> None:
    """Validate a result dict against the schema (needs the optional ``jsonschema`` package)."""
    import jsonschema

    jsonschema.validate(data, schema())
