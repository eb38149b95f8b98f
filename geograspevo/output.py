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


def write_atomic(path: str | Path, payload: bytes | str) -> Path:
    """Write ``payload`` to ``path`` through a temporary file in the same folder and a rename.

    Either the whole file appears or none: a crash or error leaves no partial output. A symbolic
    link is followed (its target is replaced, the link kept); a path that is neither a regular file
    nor a folder (``/dev/null``, ``/dev/stdout``, a named pipe) is written into, not replaced.

    Raises
    ------
    InputError
        The folder does not exist or is not writable.
    """
    path = Path(path)
    if path.is_symlink():
        path = Path(os.path.realpath(path))
    if path.exists() and not path.is_file() and not path.is_dir():  # a device or a pipe: no rename onto it
        data = payload.encode("utf-8") if isinstance(payload, str) else payload
        try:
            with open(path, "wb") as fh:
                fh.write(data)
        except OSError as err:
            raise InputError(f"cannot write: {err.strerror}", source=str(path)) from None
        return path
    folder = path.parent if str(path.parent) else Path(".")
    if not folder.is_dir():
        raise InputError("output folder does not exist", source=str(path))
    if path.is_dir():
        raise InputError("output path is a directory", source=str(path))
    data = payload.encode("utf-8") if isinstance(payload, str) else payload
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
