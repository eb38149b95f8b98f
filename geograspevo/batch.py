"""Batch detection: many scenes to one JSON each plus a JSONL index, on local processes or a Dask cluster.

One job is one scene (a cloud file, a depth image with its colour and intrinsics, or a scene
folder). Each job runs :func:`geograspevo.detect` in a worker and writes its JSON atomically;
the parent appends one line per finished job to ``OUTDIR/index.jsonl`` (flushed and fsynced),
so that an interrupted or killed run keeps every finished output and can be resumed.

Local worker processes (:class:`concurrent.futures.ProcessPoolExecutor`) and a Dask cluster
(``dask.distributed.Client(...).get_executor()``) are driven by the same submit/wait loop.
See docs/batch.md.

This module imports only the standard library and click at the top, so that ``geograspevo --help``
stays fast; numpy, Open3D and Dask are imported inside the functions that need them.
"""

from __future__ import annotations

import csv
import dataclasses
import fnmatch
import glob
import json
import logging
import math
import os
import signal
import sys
import threading
import time
from collections import deque
from concurrent.futures import FIRST_COMPLETED, BrokenExecutor, CancelledError, Future, wait
from dataclasses import dataclass
from pathlib import Path, PurePath
from typing import Any, Iterable, Protocol, Sequence, TextIO

import click

from .errors import EXIT_INTERNAL, ConfigError, GeoGraspError, InputError

__all__ = [
    "INDEX_NAME",
    "BatchJob",
    "BatchRecord",
    "BatchSummary",
    "ProgressReporter",
    "Reporter",
    "find_jobs",
    "read_manifest",
    "read_index",
    "output_name",
    "run_batch",
    "format_progress",
    "batch_command",
]

log = logging.getLogger(__name__)

INDEX_NAME = "index.jsonl"
EXIT_INTERRUPTED = 130  # the shell's convention for SIGINT
# Files a folder scan picks up by default (io.CLOUD_SUFFIXES without .txt, which would catch READMEs).
DEFAULT_CLOUD_SUFFIXES = (".ply", ".pcd", ".xyz", ".xyzn", ".xyzrgb", ".pts", ".npy")
# A folder holding a file like these is one RGB-D scene (the rule of io.load_scene for folders).
_DEPTH_PATTERNS = ("*depth*.png", "*depth*.tif*")
_MANIFEST_SOURCE_KEYS = ("path", "cloud", "depth")
_MANIFEST_KEYS = frozenset(_MANIFEST_SOURCE_KEYS + ("color", "intrinsics", "depth_unit_m"))
_WAIT_S = 0.5  # the loop wakes this often to redraw the progress line
_CAPACITY_REFRESH_S = 2.0  # how often the number of Dask worker threads is re-read
_CONNECT_TIMEOUT_S = 10
_THREAD_ENV = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")
_MAX_BARREN_RESTARTS = 3  # worker pools in a row that die before finishing anything: give up
_DIED = "internal error: a worker process died while running this input or one beside it (crash or out of memory)"


# --------------------------------------------------------------------------- jobs and records


@dataclass(frozen=True)
class BatchJob:
    """One input scene of a batch.

    Attributes
    ----------
    source : str
        A cloud file, a depth image or a scene folder (see :func:`geograspevo.load_scene`), as
        given: relative paths are relative to the current folder.
    color, intrinsics : str or None
        Colour image and camera intrinsics of a depth image.
    depth_unit_m : float or None
        Metres per raw depth unit (default: the intrinsics file's, else 0.001 for integer depth).
    """

    source: str
    color: str | None = None
    intrinsics: str | None = None
    depth_unit_m: float | None = None

    @property
    def output(self) -> str:
        """The output file name in OUTDIR, derived from ``source`` (see :func:`output_name`)."""
        return output_name(self.source)

    def absolute(self) -> "BatchJob":
        """The same job with absolute paths, for workers whose current folder differs (Dask)."""
        return dataclasses.replace(
            self,
            source=os.path.abspath(self.source),
            color=None if self.color is None else os.path.abspath(self.color),
            intrinsics=None if self.intrinsics is None else os.path.abspath(self.intrinsics),
        )


@dataclass(frozen=True)
class BatchRecord:
    """One line of ``index.jsonl``: an input, its output file and what happened.

    ``status`` is ``"ok"`` (the output JSON exists) or ``"error"`` (``error`` says why; no
    output). ``n_objects``/``n_grasped`` are None for errors; ``ms`` is the worker's wall time for
    loading, detecting and writing (None with ``timing=False``). ``settings`` fingerprints the
    gripper, seed and parameters the output was computed with.
    """

    input: str
    output: str
    status: str
    error: str | None = None
    n_objects: int | None = None
    n_grasped: int | None = None
    ms: float | None = None
    color: str | None = None
    intrinsics: str | None = None
    depth_unit_m: float | None = None
    settings: str | None = None

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> "BatchRecord":
        """Build a record from one parsed index line; unknown keys are ignored, missing ones are an error."""
        names = {f.name for f in dataclasses.fields(cls)}
        return cls(**{k: v for k, v in data.items() if k in names})


@dataclass(frozen=True)
class BatchSummary:
    """What :func:`run_batch` did.

    Attributes
    ----------
    records : tuple of BatchRecord
        One per input that has a result (this run's, or the earlier run's for skipped inputs), in
        input order. Inputs not reached before an interruption have none.
    n_inputs, n_skipped, n_processed : int
        Inputs given; already done and skipped; run in this call.
    interrupted : bool
        Stopped by Ctrl-C (or SIGTERM in the CLI) before every input was run.
    elapsed_s : float
    index_path : str
    """

    records: tuple[BatchRecord, ...]
    n_inputs: int
    n_skipped: int
    n_processed: int
    interrupted: bool
    elapsed_s: float
    index_path: str

    @property
    def n_ok(self) -> int:
        return sum(1 for r in self.records if r.status == "ok")

    @property
    def failed(self) -> tuple[BatchRecord, ...]:
        return tuple(r for r in self.records if r.status != "ok")

    @property
    def exit_code(self) -> int:
        """0 every input ok, 2 some input failed, 130 interrupted."""
        if self.interrupted:
            return EXIT_INTERRUPTED
        return 2 if self.failed else 0


@dataclass(frozen=True)
class _Outcome:
    """What a worker sends back: small, so that thousands of results cost nothing to collect."""

    status: str
    error: str | None
    n_objects: int | None
    n_grasped: int | None
    ms: float | None


def output_name(source: str | os.PathLike) -> str:
    """The output file name of an input: its path as given, separators replaced by ``__``, plus ``.json``.

    ``scans/a.pcd`` gives ``scans__a.pcd.json``, ``/data/s1`` gives ``data__s1.json``; ``..``
    becomes ``up``. The name depends only on the path as written, so the same command gives the
    same names from run to run (resume relies on it).
    """
    path = PurePath(source)
    parts = [{"..": "up"}.get(p, p) for p in path.parts if p not in (path.anchor, ".")]
    if not parts:
        parts = [os.path.basename(os.path.abspath(source)) or "root"]
    return "__".join(parts) + ".json"


# --------------------------------------------------------------------------- finding inputs


def _is_scene_folder(names: Iterable[str]) -> bool:
    return any(fnmatch.fnmatchcase(n, pat) for n in names for pat in _DEPTH_PATTERNS)


def _wanted(name: str, patterns: Sequence[str]) -> bool:
    if patterns:
        return any(fnmatch.fnmatch(name, pat) for pat in patterns)
    return os.path.splitext(name)[1].lower() in DEFAULT_CLOUD_SUFFIXES


def _scan_folder(folder: str, patterns: Sequence[str], exclude: set[str]) -> list[str]:
    """Inputs under ``folder``, sorted: cloud files, and RGB-D scene folders when no pattern is given."""
    if not patterns and _is_scene_folder(os.listdir(folder)):
        return [folder]
    found = []
    for root, dirs, files in os.walk(folder):
        dirs[:] = sorted(
            d for d in dirs if not d.startswith(".") and os.path.realpath(os.path.join(root, d)) not in exclude
        )
        if root != folder and not patterns and _is_scene_folder(files):
            found.append(root)
            dirs[:] = []
            continue
        found.extend(os.path.join(root, f) for f in sorted(files) if not f.startswith(".") and _wanted(f, patterns))
    return found


def find_jobs(inputs: Sequence[str], patterns: Sequence[str] = (), exclude: Sequence[str] = ()) -> tuple[BatchJob, ...]:
    """Expand files, folders and glob patterns into jobs, in the order given, without duplicates.

    Parameters
    ----------
    inputs : sequence of str
        Cloud files, depth images, scene folders, folders to scan recursively, or glob patterns
        (``'scans/**/*.pcd'``, expanded here if the shell did not).
    patterns : sequence of str
        File-name patterns for folder scans (``'*.pcd'``). Default: every cloud file
        (``.ply .pcd .xyz .xyzn .xyzrgb .pts .npy``) and every folder holding a ``*depth*.png``
        (one RGB-D scene; its colour and intrinsics are found as :func:`geograspevo.load_scene` does).
    exclude : sequence of str
        Folders not to scan (the output folder).

    Raises
    ------
    InputError
        An input that does not exist, or a pattern that matches nothing.
    """
    excluded = {os.path.realpath(p) for p in exclude}
    jobs, seen = [], set()
    for item in inputs:
        item = str(item)
        if os.path.exists(item):
            paths = [item]
        elif any(c in item for c in "*?["):
            paths = sorted(glob.glob(item, recursive=True))
            if not paths:
                raise InputError("the pattern matches nothing", source=item)
        else:
            raise InputError("no such file or folder", source=item)
        for path in paths:
            found = _scan_folder(path, patterns, excluded) if os.path.isdir(path) else [path]
            for source in found:
                key = os.path.normpath(os.path.abspath(source))
                if key not in seen:
                    seen.add(key)
                    jobs.append(BatchJob(source=os.path.normpath(source)))
    return tuple(jobs)


def _manifest_rows(path: Path) -> list[tuple[int, Any]]:
    suffix = path.suffix.lower()
    try:
        if suffix == ".csv":
            with open(path, newline="", encoding="utf-8-sig") as fh:
                reader = csv.DictReader(fh)
                return [
                    (reader.line_num, row)
                    for row in reader
                    if any((v or "").strip() for v in row.values() if isinstance(v, str))
                ]
        if suffix in (".jsonl", ".ndjson"):
            rows = []
            with open(path, encoding="utf-8-sig") as fh:
                for number, line in enumerate(fh, 1):
                    if line.strip():
                        try:
                            rows.append((number, json.loads(line)))
                        except ValueError as err:
                            raise ConfigError(f"line {number}: not JSON ({err})", source=str(path)) from None
                        except RecursionError:
                            raise ConfigError(f"line {number}: not JSON (nested too deeply)", source=str(path)) from None
            return rows
    except csv.Error as err:  # a field over the csv module's size limit, a NUL byte
        raise ConfigError(f"not a readable CSV manifest: {err}", source=str(path)) from None
    except OSError as err:
        raise ConfigError(f"cannot read: {err.strerror}", source=str(path)) from None
    except UnicodeDecodeError:
        raise ConfigError("not a UTF-8 text file", source=str(path)) from None
    raise ConfigError(f"unknown manifest type {suffix!r}", source=str(path), hint="use a .csv or .jsonl file")


def read_manifest(path: str | os.PathLike) -> tuple[BatchJob, ...]:
    """Read a CSV or JSONL manifest: one input per row, in file order.

    Columns (CSV header or JSON keys): ``path`` (a cloud file, depth image or scene folder; ``cloud``
    and ``depth`` are accepted as synonyms, exactly one per row), and optionally ``color``,
    ``intrinsics`` and ``depth_unit_m``. Relative paths are relative to the manifest's folder.

    Raises
    ------
    ConfigError
        Unreadable file, unknown column, a row without a path or with two, a bad ``depth_unit_m``.
    """
    path = Path(path)
    if path.is_dir():
        raise ConfigError("is a folder, expected a CSV or JSONL manifest (give a folder as INPUTS)", source=str(path))
    if not path.is_file():
        raise ConfigError("no such file", source=str(path))
    base = path.parent
    jobs = []
    for number, row in _manifest_rows(path):
        where = f"line {number}"
        if not isinstance(row, dict):
            raise ConfigError(f"{where}: expected a JSON object, got {type(row).__name__}", source=str(path))
        if None in row:
            raise ConfigError(f"{where}: more values than columns", source=str(path))
        unknown = sorted(set(row) - _MANIFEST_KEYS)
        if unknown:
            raise ConfigError(
                f"{where}: unknown column {unknown[0]!r}",
                source=str(path),
                hint="expected path (or cloud, depth), color, intrinsics, depth_unit_m",
            )
        values = {}
        for key, value in row.items():
            if value is None or (isinstance(value, str) and not value.strip()):
                continue
            if key == "depth_unit_m":
                try:
                    if isinstance(value, bool):  # JSON true is not 1.0
                        raise TypeError
                    values[key] = float(value)
                except (TypeError, ValueError):
                    raise ConfigError(
                        f"{where}: depth_unit_m: expected a number, got {value!r}", source=str(path)
                    ) from None
                if not (values[key] > 0 and math.isfinite(values[key])):
                    raise ConfigError(f"{where}: depth_unit_m must be a positive finite number, got {value!r}", source=str(path))
            elif isinstance(value, str):
                if "\0" in value:
                    raise ConfigError(f"{where}: {key}: the path holds a NUL byte", source=str(path))
                values[key] = str(base / value.strip())
            else:
                raise ConfigError(f"{where}: {key}: expected a path string, got {value!r}", source=str(path))
        sources = [values.pop(k) for k in _MANIFEST_SOURCE_KEYS if k in values]
        if len(sources) != 1:
            raise ConfigError(
                f"{where}: expected exactly one of path, cloud, depth, got {len(sources)}", source=str(path)
            )
        jobs.append(BatchJob(source=sources[0], **values))
    return tuple(jobs)


def _check_unique(jobs: Sequence[BatchJob]) -> None:
    by_name: dict[str, BatchJob] = {}
    for job in jobs:
        other = by_name.setdefault(job.output, job)
        if other is not job:
            raise InputError(
                f"two inputs give the same output name {job.output!r}: {other.source} and {job.source}",
                hint="give each input once, or run them into separate output folders",
            )


# --------------------------------------------------------------------------- the index


def _parse_index(data: bytes, source: str) -> list[BatchRecord]:
    records = []
    for number, line in enumerate(data.splitlines(), 1):
        if not line.strip():
            continue
        try:
            records.append(BatchRecord.from_dict(json.loads(line)))
        except (ValueError, TypeError, AttributeError):
            log.warning("%s: line %d is not a batch record, ignored", source, number)
    return records


def read_index(path: str | os.PathLike) -> list[BatchRecord]:
    """The records of an ``index.jsonl``, in file order; a malformed or truncated line is skipped.

    A run appends a line per finished input, so an input can appear more than once (a failure,
    then a success on resume): the last line wins. The index is rewritten without repeats at the
    end of each run.
    """
    path = Path(path)
    if not path.is_file():
        return []
    return _parse_index(path.read_bytes(), str(path))


class _IndexFile:
    """The open, locked ``index.jsonl`` of a run: earlier records, then one appended line per result."""

    def __init__(self, path: Path) -> None:
        self.path = path
        try:
            self._fh = open(path, "a+b")  # closed by close() or close_and_rewrite()
        except OSError as err:
            raise InputError(f"cannot write the index: {err.strerror}", source=str(path)) from None
        try:
            self._lock()
            self._fh.seek(0)
            data = self._fh.read()
            if data and not data.endswith(b"\n"):  # a run killed in the middle of a line
                keep = data.rfind(b"\n") + 1
                log.warning("%s: dropped a truncated last line", path)
                self._fh.truncate(keep)
                data = data[:keep]
            self.earlier = _parse_index(data, str(path))
        except BaseException:
            self._fh.close()
            raise

    def _lock(self) -> None:
        try:
            import fcntl
        except ImportError:  # pragma: no cover - Windows: no lock
            return
        try:
            fcntl.flock(self._fh.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            raise InputError(
                "another geograspevo batch is writing to this folder", source=str(self.path.parent)
            ) from None

    def append(self, record: BatchRecord) -> None:
        self._fh.write((json.dumps(record.to_dict()) + "\n").encode("utf-8"))
        self._fh.flush()
        os.fsync(self._fh.fileno())

    def close_and_rewrite(self, records: Sequence[BatchRecord]) -> None:
        """Replace the appended log by ``records``, one line each, atomically."""
        from .output import write_atomic

        self._fh.close()
        write_atomic(self.path, "".join(json.dumps(r.to_dict()) + "\n" for r in records))

    def close(self) -> None:
        self._fh.close()


def _remove_stale_temporaries(outdir: Path, names: set[str]) -> int:
    """Delete ``.NAME.*.tmp`` files (output.write_atomic's) of a run killed while writing ``NAME``."""
    removed = 0
    for entry in os.scandir(outdir):
        if entry.name.startswith(".") and entry.name.endswith(".tmp") and entry.is_file():
            target = entry.name[1:-4].rpartition(".")[0]
            if target in names:
                try:
                    os.unlink(entry.path)
                    removed += 1
                except OSError:
                    pass
    if removed:
        log.info("%s: removed %d temporary file(s) of an interrupted run", outdir, removed)
    return removed


# --------------------------------------------------------------------------- resume


def _settings_fingerprint(gripper, seed: int, params) -> str:
    """A short hash of what determines an output besides the input: gripper, seed, params, package version."""
    import hashlib

    from . import __version__

    spec = dataclasses.replace(gripper, source="")
    text = repr((__version__, spec, int(seed), params))
    return hashlib.sha1(text.encode("utf-8")).hexdigest()[:16]


def _expected_fields(gripper, seed: int, params) -> dict[str, Any]:
    """Keys an output computed with these settings has (a subset of its JSON; see pipeline.detect)."""
    from .params import RankingWeights

    weights = params.weights or gripper.weights or RankingWeights()
    return {
        "seed": int(seed),
        "gripper": {
            "name": gripper.name,
            "n_fingers": gripper.n_fingers,
            "tip_size_mm": gripper.tip_size_mm,
            "max_opening_m": gripper.max_opening_m,
            "fingers": [gripper.thumb_name] + [f.name for f in gripper.fingers],
        },
        "params": {"weights": weights.to_dict(), "top_k": params.top_k, "filter": dataclasses.asdict(params.filter), "veil": dataclasses.asdict(params.veil)},
    }


def _contains(data: Any, expected: Any) -> bool:
    if isinstance(expected, dict):
        return isinstance(data, dict) and all(k in data and _contains(data[k], v) for k, v in expected.items())
    return data == expected


def _newest_mtime(job: BatchJob) -> float:
    times = []
    for path in (job.source, job.color, job.intrinsics):
        if path is None:
            continue
        try:
            if os.path.isdir(path):
                times.extend(e.stat().st_mtime for e in os.scandir(path) if e.is_file())
            else:
                times.append(os.stat(path).st_mtime)
        except OSError:
            pass
    return max(times, default=0.0)


def _finished_output(out_path: Path, job: BatchJob, expected: dict[str, Any]) -> dict[str, Any] | None:
    """The parsed output JSON if it is complete, current and computed with the expected settings, else None."""
    from .result import SCHEMA_VERSION

    try:
        mtime = out_path.stat().st_mtime
        data = json.loads(out_path.read_bytes())
    except (OSError, ValueError):
        return None
    if not isinstance(data, dict) or data.get("schema_version") != SCHEMA_VERSION:
        return None
    if not isinstance(data.get("objects"), list) or not _contains(data, expected):
        return None
    if mtime < _newest_mtime(job):
        log.info("%s: the input is newer than its output, recomputing", job.source)
        return None
    return data


def _record(job: BatchJob, outcome: _Outcome, settings: str) -> BatchRecord:
    return BatchRecord(
        input=job.source,
        output=job.output,
        status=outcome.status,
        error=outcome.error,
        n_objects=outcome.n_objects,
        n_grasped=outcome.n_grasped,
        ms=outcome.ms,
        color=job.color,
        intrinsics=job.intrinsics,
        depth_unit_m=job.depth_unit_m,
        settings=settings if outcome.status == "ok" else None,
    )


def _skipped_record(
    job: BatchJob, data: dict[str, Any], earlier: BatchRecord | None, settings: str, timing: bool
) -> BatchRecord:
    return _record(job, _finished_outcome(data, earlier, timing), settings)


def _finished_outcome(data: dict[str, Any], earlier: BatchRecord | None, timing: bool) -> _Outcome:
    """The outcome a finished output (``data``, checked by ``_finished_output``) stands for."""
    ms = None
    if timing:
        if earlier is not None and earlier.ms is not None:
            ms = earlier.ms
        elif isinstance(data.get("timing_ms"), dict):
            ms = data["timing_ms"].get("total")
    objects = data["objects"]
    return _Outcome("ok", None, len(objects), sum(1 for o in objects if isinstance(o, dict) and o.get("grasps")), ms)


# --------------------------------------------------------------------------- workers


_PARENT_POLL_S = 1.0  # a worker checks this often that the batch process is still there


def _exit_with_parent(parent_pid: int) -> None:
    """Exit this worker process when its parent dies (killed with SIGKILL, or by the OOM
    killer: it cannot stop its workers then, and they would wait for jobs for ever)."""
    while True:
        time.sleep(_PARENT_POLL_S)
        if os.getppid() != parent_pid:
            os._exit(1)


def _init_worker(log_level: int, parent_pid: int | None = None) -> None:
    """Initializer of a local worker process: ignore Ctrl-C (the parent decides), one thread,
    import Open3D once, and exit when the parent process dies."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    if parent_pid is not None:
        threading.Thread(target=_exit_with_parent, args=(parent_pid,), name="geograspevo-parent-watch", daemon=True).start()
    # Parallelism comes from the processes. OpenMP (Open3D) and BLAS threads on top of them
    # oversubscribe the cores; on small clouds they also make one detect() 2-4x slower.
    for name in _THREAD_ENV:
        os.environ.setdefault(name, "1")
    handler = logging.StreamHandler(sys.stderr)
    handler.setFormatter(logging.Formatter("%(levelname)s: %(message)s"))
    root = logging.getLogger("geograspevo")
    root.handlers[:] = [handler]
    root.setLevel(log_level)
    try:
        from . import pipeline  # noqa: F401 - numpy, scipy and the package, once per worker
        from ._o3d import o3d

        o3d()
    except Exception as err:  # noqa: BLE001 - each job then reports the problem as its error
        log.debug("worker start-up: %s", err)


def _process(job: BatchJob, out_path: str, gripper, seed: int, params, timing: bool) -> _Outcome:
    """Run one job in a worker: load, detect, write the JSON atomically; never raises for a bad input."""
    start = time.perf_counter()

    def failed(message: str) -> _Outcome:
        return _Outcome("error", message, None, None, None)

    try:
        from .io import load_scene
        from .output import dumps, write_atomic
        from .pipeline import detect

        scene = load_scene(job.source, color=job.color, intrinsics=job.intrinsics, depth_unit_m=job.depth_unit_m)
        result = detect(scene, gripper, seed=seed, params=params)
        write_atomic(out_path, dumps(result.to_dict(timing=timing)))
    except GeoGraspError as err:
        return failed(str(err))
    except MemoryError:
        return failed("out of memory (try a smaller cloud or a tighter box)")
    except Exception as err:  # noqa: BLE001 - one bad input must not stop the batch
        first = str(err).splitlines()[0] if str(err) else ""
        return failed(f"internal error: {type(err).__name__}: {first}")
    ms = round((time.perf_counter() - start) * 1000.0, 1) if timing else None
    return _Outcome("ok", None, len(result.objects), result.n_grasped, ms)


def _worker_check(outdir: str) -> dict[str, Any]:
    """Run on each Dask worker before the batch: package version and whether it sees OUTDIR."""
    from . import __version__

    return {"version": __version__, "outdir": os.path.isdir(outdir) and os.access(outdir, os.W_OK)}


class _LocalBackend:
    """Worker processes on this machine (``workers=0``: one thread of this process, for debugging)."""

    local = True

    def __init__(self, workers: int) -> None:
        self.workers = workers
        self._start()

    def _start(self) -> None:
        if self.workers == 0:
            from concurrent.futures import ThreadPoolExecutor

            self.executor = ThreadPoolExecutor(max_workers=1, thread_name_prefix="geograspevo-batch")
            return
        import multiprocessing
        from concurrent.futures import ProcessPoolExecutor

        # spawn: a fresh interpreter per worker, safe with the threads Open3D and the parent may hold.
        self.executor = ProcessPoolExecutor(
            max_workers=self.workers,
            mp_context=multiprocessing.get_context("spawn"),
            initializer=_init_worker,
            initargs=(logging.getLogger("geograspevo").getEffectiveLevel(), os.getpid()),
        )

    def capacity(self) -> int:
        return 2 * max(self.workers, 1)

    def submit(self, *args) -> Future:
        return self.executor.submit(_process, *args)

    def restart(self) -> None:
        self.executor.shutdown(wait=False, cancel_futures=True)
        self._start()

    def terminate(self) -> None:
        """Stop now: kill the worker processes (their partial temporary files are removed by the caller)."""
        executor = self.executor
        processes = list((getattr(executor, "_processes", None) or {}).values())
        executor.shutdown(wait=False, cancel_futures=True)
        for process in processes:
            process.terminate()
        for process in processes:
            process.join(timeout=5)

    def close(self, cancel: bool = False) -> None:
        """Wait for the jobs started; with ``cancel`` (an interrupted run), drop those not started."""
        self.executor.shutdown(wait=True, cancel_futures=cancel)


def _reachable(address: str) -> None:
    """Raise ConfigError unless a TCP connection to a Dask scheduler ``address`` (``tcp://HOST:PORT``
    or ``HOST:PORT``; ``tls://`` alike) opens within
    ``_CONNECT_TIMEOUT_S``: an unknown host, a bad port or a refused connection fail at once,
    with one line, instead of after the client's timeout. Other protocols are left to Dask."""
    import socket
    from urllib.parse import urlsplit

    text = address if "://" in address else f"tcp://{address}"
    parts = urlsplit(text)
    if parts.scheme not in ("tcp", "tls"):
        return
    hint = "give the scheduler's address as tcp://HOST:PORT (`dask scheduler` prints it)"
    try:
        host, port = parts.hostname, parts.port
    except ValueError as err:
        raise ConfigError(f"bad Dask scheduler address {address!r}: {err}", hint=hint) from None
    if not host or parts.path not in ("", "/"):
        raise ConfigError(f"bad Dask scheduler address {address!r}", hint=hint)
    if not port:
        raise ConfigError(f"bad Dask scheduler address {address!r}: no port", hint=hint)
    try:
        socket.create_connection((host, port), timeout=_CONNECT_TIMEOUT_S).close()
    except socket.gaierror:
        raise ConfigError(f"cannot connect to the Dask scheduler {address}: unknown host {host!r}", hint=hint) from None
    except OSError as err:
        reason = err.strerror or type(err).__name__
        raise ConfigError(
            f"cannot connect to the Dask scheduler {address}: {reason}",
            hint="start one with `dask scheduler` and workers with `dask worker tcp://HOST:8786`",
        ) from None


class _DaskBackend:
    """The workers of a Dask distributed cluster, through ``Client.get_executor()``."""

    local = False

    def __init__(self, scheduler, outdir: Path) -> None:
        try:
            from dask.distributed import Client
        except ImportError:
            from ._o3d import DependencyError

            raise DependencyError(
                "running on a Dask cluster needs dask.distributed", hint="pip install 'geograspevo[dask]'"
            ) from None
        self._own = isinstance(scheduler, str)
        if self._own:
            _reachable(scheduler)  # before a Client exists: a failed one complains again when collected
            try:
                self.client = Client(scheduler, timeout=_CONNECT_TIMEOUT_S, set_as_default=False)
            except (OSError, ValueError, TypeError) as err:
                first = str(err).splitlines()[0] if str(err) else type(err).__name__
                raise ConfigError(
                    f"cannot connect to the Dask scheduler {scheduler}: {first}",
                    hint="start one with `dask scheduler` and workers with `dask worker tcp://HOST:8786`",
                ) from None
        else:
            self.client = scheduler
        try:
            self.executor = self.client.get_executor(pure=False)
            self._check_workers(outdir)
        except BaseException:
            self.close()
            raise
        self._capacity, self._capacity_time = 2, -1e9

    def _check_workers(self, outdir: Path) -> None:
        from . import __version__

        try:
            answers = self.client.run(_worker_check, str(outdir))
        except Exception as err:  # noqa: BLE001 - whatever a worker raised, e.g. ModuleNotFoundError
            raise ConfigError(
                f"a Dask worker cannot run geograspevo: {type(err).__name__}: {err}",
                hint="install the same geograspevo version on every worker machine",
            ) from None
        if not answers:
            log.warning("the Dask scheduler has no worker yet: waiting for workers to connect")
        for worker, answer in sorted(answers.items()):
            if not answer["outdir"]:
                raise ConfigError(
                    f"Dask worker {worker} cannot write to the output folder",
                    source=str(outdir),
                    hint="workers need the input and output paths at the same place (a shared filesystem)",
                )
            if answer["version"] != __version__:
                log.warning("Dask worker %s runs geograspevo %s, this is %s", worker, answer["version"], __version__)

    def capacity(self) -> int:
        now = time.monotonic()
        if now - self._capacity_time > _CAPACITY_REFRESH_S:
            try:
                self._capacity = max(2, 2 * sum(self.client.nthreads().values()))
            except Exception as err:  # noqa: BLE001 - keep the last known value
                log.debug("cannot read the cluster size: %s", err)
            self._capacity_time = now
        return self._capacity

    def submit(self, *args) -> Future:
        return self.executor.submit(_process, *args)

    def restart(self) -> None:  # pragma: no cover - Dask reschedules lost tasks itself
        pass

    def terminate(self) -> None:
        """Cancel what is in flight; tasks already running on a worker may still finish their (atomic) write."""
        self.executor.shutdown(wait=False)

    def close(self, cancel: bool = False) -> None:
        """Close the client this backend opened (``cancel``: the jobs were cancelled by ``_drive``)."""
        if self._own:
            self.client.close()


# --------------------------------------------------------------------------- progress


def _duration(seconds: float | None) -> str:
    if seconds is None:
        return "--:--"
    seconds = int(round(seconds))
    hours, rest = divmod(seconds, 3600)
    return f"{hours}:{rest // 60:02d}:{rest % 60:02d}" if hours else f"{rest // 60}:{rest % 60:02d}"


def format_progress(done: int, total: int, failed: int, elapsed_s: float, width: int = 24) -> str:
    """One progress line: ``[#####-----] 37/120  0:15  2.4/s  ETA 0:35  1 failed``.

    Done out of total, the time elapsed, the rate ``done / elapsed_s`` and the time what remains
    takes at that rate (``--:--`` before the first result).
    """
    rate = done / elapsed_s if elapsed_s > 0 else 0.0
    eta = (total - done) / rate if rate > 0 else None
    filled = int(width * done / total) if total else width
    bar = "#" * filled + "-" * (width - filled)
    text = f"[{bar}] {done}/{total}  {_duration(elapsed_s)}  {rate:.1f}/s  ETA {_duration(eta)}"
    return text + (f"  {failed} failed" if failed else "")


class Reporter(Protocol):
    """What :func:`run_batch` tells about its progress."""

    def start(self, total: int, skipped: int) -> None: ...
    def update(self, record: BatchRecord) -> None: ...
    def tick(self) -> None: ...
    def note(self, text: str) -> None: ...
    def close(self) -> None: ...


class _LogReporter:
    """The default reporter of :func:`run_batch`: failures and notes to the log, no progress line."""

    def start(self, total: int, skipped: int) -> None:
        log.info("batch: %d input(s) to run, %d already done", total, skipped)

    def update(self, record: BatchRecord) -> None:
        if record.status != "ok":
            log.warning("%s", record.error)

    def tick(self) -> None:
        pass

    def note(self, text: str) -> None:
        log.warning("%s", text)

    def close(self) -> None:
        pass


class ProgressReporter:
    """Progress on a stream: a redrawn bar on a terminal, else a plain line every ``interval_s``.

    Failed inputs and notes are always written, on their own line; ``show_progress=False``
    (``-q``) writes only those.
    """

    def __init__(self, stream: TextIO, tty: bool, interval_s: float = 10.0, show_progress: bool = True) -> None:
        self.stream, self.tty, self.interval_s, self.show = stream, tty, interval_s, show_progress
        self.total = self.done = self.failed = 0
        self._start = self._last = time.monotonic()
        self._drawn = False

    def _line(self) -> str:
        return format_progress(self.done, self.total, self.failed, time.monotonic() - self._start)

    def _draw(self, force: bool = False) -> None:
        if not self.show or not self.total:
            return
        now = time.monotonic()
        if self.tty:
            if force or now - self._last >= 0.1:
                self.stream.write("\r" + self._line() + "\x1b[K")
                self.stream.flush()
                self._drawn, self._last = True, now
        elif force or now - self._last >= self.interval_s:
            self.stream.write("batch: " + self._line() + "\n")
            self.stream.flush()
            self._last = now

    def _clear(self) -> None:
        if self._drawn:
            self.stream.write("\r\x1b[K")
            self._drawn = False

    def start(self, total: int, skipped: int) -> None:
        self.total, self._start, self._last = total, time.monotonic(), time.monotonic()
        if skipped and self.show:
            self.note(f"resuming: {skipped} input(s) already done, {total} to run")
        self._draw(force=self.tty)

    def update(self, record: BatchRecord) -> None:
        self.done += 1
        if record.status != "ok":
            self.failed += 1
            self.note(f"error: {record.error}")
        self._draw(force=self.tty and self.done == self.total)

    def tick(self) -> None:
        self._draw()

    def note(self, text: str) -> None:
        self._clear()
        self.stream.write(text + "\n")
        self.stream.flush()
        self._draw(force=self.tty)

    def close(self) -> None:
        if self.tty:
            self._clear()
        elif self.show and self.total and self.done:
            self._draw(force=True)
        self.stream.flush()


# --------------------------------------------------------------------------- the run


def _drive(backend, todo: Sequence[BatchJob], job_args, on_outcome, reporter: Reporter) -> bool:
    """Submit the jobs with at most ``backend.capacity()`` in flight and hand each outcome on.

    Returns True if interrupted (KeyboardInterrupt): the first one stops new submissions and waits
    for the jobs in flight; a second one stops those at once.
    """
    queue = deque(todo)
    running: dict[Future, BatchJob] = {}
    delivered = barren = 0  # results since the last pool restart; restarts in a row without any

    def collect(fut: Future, job: BatchJob) -> bool:
        """Hand on one finished future; False if it died with its worker process."""
        try:
            outcome = fut.result()
        except BrokenExecutor:
            return False
        except CancelledError:
            outcome = _Outcome("error", "cancelled", None, None, None)
        except Exception as err:  # noqa: BLE001 - e.g. dask's KilledWorker, a lost connection
            first = str(err).splitlines()[0] if str(err) else ""
            outcome = _Outcome("error", f"internal error: {type(err).__name__}: {first}", None, None, None)
        on_outcome(job, outcome)
        return True

    try:
        while queue or running:
            capacity = backend.capacity()
            while queue and len(running) < capacity:
                job = queue.popleft()
                running[backend.submit(job.absolute(), *job_args(job))] = job
            done, _ = wait(list(running), timeout=_WAIT_S, return_when=FIRST_COMPLETED)
            broken = []
            for fut in done:
                job = running[fut]
                ok = collect(fut, job)
                del running[fut]  # only once handed on: a Ctrl-C in between hands it on again below
                if ok:
                    delivered += 1
                else:
                    broken.append(job)
            if broken:
                # A worker process died (a crash in native code, the OOM killer): every job in
                # flight is lost with the pool. Record them and go on with a fresh pool.
                for fut, job in list(running.items()):
                    if not fut.done():
                        wait([fut])
                    if not collect(fut, job):
                        on_outcome(job, _Outcome("error", _DIED, None, None, None))
                for job in broken:
                    on_outcome(job, _Outcome("error", _DIED, None, None, None))
                running.clear()
                barren = 0 if delivered else barren + 1
                if barren >= _MAX_BARREN_RESTARTS:
                    raise RuntimeError(
                        f"the worker processes died {barren} times in a row without finishing an input "
                        "(from Python: is the main module guarded by `if __name__ == '__main__':`?)"
                    )
                backend.restart()
                delivered = 0
            reporter.tick()
        return False
    except KeyboardInterrupt:
        pass
    # A Ctrl-C while a finished job was being handed on (its output written, its index line
    # perhaps not) left it in ``running``: it is handed on again below (the last record wins).
    if backend.local:
        for fut in running:
            fut.cancel()  # only those not started yet
    live = {f: j for f, j in running.items() if not f.cancelled()}
    if live:
        reporter.note(
            f"interrupted: waiting for the {len(live)} input(s) in progress to finish (Ctrl-C again to stop them now)"
        )
    try:
        while live:
            done, _ = wait(list(live), timeout=_WAIT_S, return_when=FIRST_COMPLETED)
            for fut in done:
                collect(fut, live.pop(fut))
            reporter.tick()
    except KeyboardInterrupt:
        reporter.note(f"stopping the {len(live)} input(s) in progress now")
        backend.terminate()
    return True


def run_batch(
    jobs: Sequence[BatchJob],
    outdir: str | os.PathLike,
    gripper="paper-3f",
    seed: int = 0,
    params=None,
    *,
    timing: bool = True,
    overwrite: bool = False,
    workers: int = 1,
    scheduler=None,
    reporter: Reporter | None = None,
) -> BatchSummary:
    """Run :func:`geograspevo.detect` on every job; one JSON per input in ``outdir`` plus ``index.jsonl``.

    Parameters
    ----------
    jobs : sequence of BatchJob
        From :func:`find_jobs` and/or :func:`read_manifest`. Output names must be unique.
    outdir : path
        Created if missing. Holds ``NAME.json`` per input (see :func:`output_name`) and the index.
    gripper : GripperSpec, shipped name or YAML path
        Loaded once here; workers receive the loaded spec (a YAML path need not exist on them).
    seed : int
    params : DetectParams, optional
    timing : bool
        False writes ``timing_ms: null`` and ``ms: null``: identical bytes from run to run.
    overwrite : bool
        Recompute inputs whose output is already there and valid (default: skip them).
    workers : int
        Local worker processes; 0 runs the jobs in a thread of this process (for debugging).
    scheduler : str or dask.distributed.Client, optional
        A Dask scheduler address (``tcp://HOST:8786``) or a connected client: run the jobs on that
        cluster instead of local processes. Needs the ``dask`` extra.
    reporter : Reporter, optional
        Progress display; default: failures to the log.

    Returns
    -------
    BatchSummary
        Its ``exit_code`` is 0 (all ok), 2 (some input failed) or 130 (interrupted). A Ctrl-C is
        handled here: it stops the batch, keeps every finished output and the index, and returns.

    Raises
    ------
    InputError, ConfigError
        Unusable gripper, output folder or scheduler, or two inputs with the same output name;
        raised before any job runs. A bad input does not raise: it gets an error record.
    """
    from .gripper import load_gripper
    from .params import DetectParams

    started = time.monotonic()
    reporter = reporter or _LogReporter()
    spec = load_gripper(gripper)
    params = params or DetectParams()
    jobs = tuple(dict.fromkeys(jobs))  # the same input given twice (e.g. a folder and a manifest) runs once
    _check_unique(jobs)
    outdir = Path(os.path.abspath(outdir))
    if outdir.exists() and not outdir.is_dir():
        raise InputError("the output path is not a folder", source=str(outdir))
    created = not outdir.exists()
    try:
        outdir.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        raise InputError(f"cannot create the output folder: {err.strerror}", source=str(outdir)) from None
    settings = _settings_fingerprint(spec, seed, params)
    expected = _expected_fields(spec, seed, params)

    index = _IndexFile(outdir / INDEX_NAME)
    try:
        _remove_stale_temporaries(outdir, {job.output for job in jobs} | {INDEX_NAME})
        earlier = {r.output: r for r in index.earlier}  # the last line of each output wins
        results: dict[str, BatchRecord] = {}
        todo = []
        for job in jobs:
            prior = earlier.get(job.output)
            data = None
            if not overwrite and (prior is None or prior.settings in (None, settings)):
                data = _finished_output(outdir / job.output, job, expected)
            if data is None:
                todo.append(job)
            else:
                results[job.output] = _skipped_record(
                    job, data, prior if prior and prior.status == "ok" else None, settings, timing
                )
        n_skipped = len(results)
        reporter.start(len(todo), n_skipped)

        def on_outcome(job: BatchJob, outcome: _Outcome) -> None:
            record = _record(job, outcome, settings)
            results[job.output] = record
            index.append(record)
            reporter.update(record)

        def job_args(job: BatchJob) -> tuple:
            return (str(outdir / job.output), spec, seed, params, timing)

        interrupted = False
        if todo:
            backend = _DaskBackend(scheduler, outdir) if scheduler is not None else _LocalBackend(workers)
            try:
                interrupted = _drive(backend, todo, job_args, on_outcome, reporter)
            finally:
                backend.close(cancel=interrupted)
                if interrupted:
                    _remove_stale_temporaries(outdir, {job.output for job in todo})
            if interrupted:
                # A Ctrl-C between handing a job to a worker and noting it lost its future: its
                # output, if the worker finished it, is recorded as a finished one is on resume.
                for job in todo:
                    if job.output not in results:
                        data = _finished_output(outdir / job.output, job, expected)
                        if data is not None:
                            on_outcome(job, _finished_outcome(data, None, timing))
        reporter.close()
        # The final index: this run's inputs in input order (an input not reached keeps its earlier
        # failure, if any), then the earlier records of inputs that are not part of this run.
        names = {job.output for job in jobs}
        final = []
        for job in jobs:
            record = results.get(job.output) or earlier.get(job.output)
            if record is not None and (job.output in results or record.status != "ok"):
                final.append(record)
        final.extend(r for name, r in earlier.items() if name not in names)
    except BaseException:
        index.close()
        if created:  # nothing run (an unreachable scheduler): leave no empty folder behind
            _remove_if_empty(outdir)
        raise
    index.close_and_rewrite(final)
    return BatchSummary(
        records=tuple(r for r in final if r.output in names),
        n_inputs=len(jobs),
        n_skipped=n_skipped,
        n_processed=len(results) - n_skipped,
        interrupted=interrupted,
        elapsed_s=time.monotonic() - started,
        index_path=str(index.path),
    )


# --------------------------------------------------------------------------- the command


def _remove_if_empty(outdir: Path) -> None:
    """Remove a folder that holds nothing but an empty index."""
    try:
        entries = list(outdir.iterdir())
        if all(e.name == INDEX_NAME and e.is_file() and e.stat().st_size == 0 for e in entries):
            for e in entries:
                e.unlink()
            outdir.rmdir()
    except OSError:
        pass


def _raise_keyboard_interrupt(signum, frame):  # pragma: no cover - exercised by a real SIGTERM
    raise KeyboardInterrupt


@click.command("batch")
@click.argument("inputs", nargs=-1)
@click.option(
    "-o",
    "--output",
    "outdir",
    required=True,
    type=click.Path(file_okay=False, path_type=Path),
    help="Folder for one JSON per input and index.jsonl (created if missing).",
)
@click.option(
    "-m",
    "--manifest",
    multiple=True,
    type=click.Path(path_type=Path),
    help="CSV or JSONL list of inputs (path, color, intrinsics, depth_unit_m); repeatable.",
)
@click.option(
    "--pattern",
    multiple=True,
    help="File-name pattern for folder scans, e.g. '*.pcd' (repeatable; default: cloud files and RGB-D scene folders).",
)
@click.option("-g", "--gripper", default="paper-3f", show_default=True, help="Shipped gripper name or a YAML file.")
@click.option("--seed", type=click.IntRange(min=0), default=0, show_default=True, help="Seed of the RANSAC plane fit.")
@click.option("-k", "--top-k", type=click.IntRange(1, 100), default=5, show_default=True, help="Grasps per object.")
@click.option(
    "-j",
    "--workers",
    type=click.IntRange(0, 512),
    default=1,
    show_default=True,
    help="Local worker processes (0: in this process).",
)
@click.option(
    "--scheduler",
    metavar="tcp://HOST:PORT",
    help="Run on this Dask scheduler's workers instead (needs geograspevo[dask]).",
)
@click.option("--no-split", is_flag=True, help="Plain Euclidean clusters: do not split touching or stacked objects.")
@click.option(
    "--keep-mixed-pixels", is_flag=True, help="Keep a depth image's mixed pixels in the clustering (as detect)."
)
@click.option("--no-timing", is_flag=True, help="timing_ms and ms as null, for byte-identical repeated runs.")
@click.option("--overwrite", is_flag=True, help="Recompute inputs whose output already exists.")
@click.pass_context
def batch_command(
    ctx, inputs, outdir, manifest, pattern, gripper, seed, top_k, workers, scheduler, no_split, keep_mixed_pixels, no_timing, overwrite
):
    """Detect grasps in many scenes: one JSON per input in OUTDIR, plus OUTDIR/index.jsonl.

    INPUTS are cloud files, depth-image scene folders, folders to scan recursively, or glob
    patterns. A run that stops (Ctrl-C, a crash) is resumed by running the same command again:
    inputs whose output is there and valid are skipped. A failed input is recorded in the index
    with its error and the run goes on.

    \b
    Exit codes: 0 every input ok, 2 some input failed (or invalid usage/configuration),
    3 internal error, 130 interrupted.
    """
    from .params import ClusterParams, DetectParams, VeilParams

    root = ctx.find_root().obj or {}
    if not inputs and not manifest:
        raise click.UsageError("give INPUTS or --manifest")
    if scheduler and ctx.get_parameter_source("workers") == click.core.ParameterSource.COMMANDLINE:
        raise click.UsageError("--workers and --scheduler exclude each other: the cluster's workers run the jobs")
    reporter = ProgressReporter(sys.stderr, tty=sys.stderr.isatty(), show_progress=not root.get("quiet"))
    main_thread = _in_main_thread()
    previous = signal.getsignal(signal.SIGTERM) if main_thread else None
    previous_int = None
    try:
        listed = [(m, read_manifest(m)) for m in manifest]
        for m, rows in listed:
            if not rows:
                raise ConfigError("the manifest lists no inputs (a header alone, or only blank rows)", source=str(m))
        jobs = find_jobs(inputs, pattern, exclude=[outdir]) + tuple(j for _, rows in listed for j in rows)
        if not jobs:
            raise InputError("no inputs found", hint="check the folder, or give --pattern")
        if main_thread:
            signal.signal(signal.SIGTERM, _raise_keyboard_interrupt)  # a polite kill stops like Ctrl-C
            previous_int = signal.getsignal(signal.SIGINT)
            signal.signal(signal.SIGINT, signal.default_int_handler)  # even if started with SIGINT ignored
        summary = run_batch(
            jobs,
            outdir,
            gripper=gripper,
            seed=seed,
            params=DetectParams(top_k=top_k, cluster=ClusterParams(split=not no_split), veil=VeilParams(enabled=not keep_mixed_pixels)),
            timing=not no_timing,
            overwrite=overwrite,
            workers=workers,
            scheduler=scheduler,
            reporter=reporter,
        )
    except GeoGraspError as err:
        if root.get("debug"):
            raise
        click.echo(f"error: {err}", err=True)
        ctx.exit(err.exit_code)
    except KeyboardInterrupt:  # before or after the jobs ran; while they run, run_batch handles it
        click.echo("interrupted", err=True)
        ctx.exit(EXIT_INTERRUPTED)
    except Exception as err:  # noqa: BLE001 - the last line of defence of a CLI, as in cli._guarded
        if root.get("debug"):
            raise
        first = str(err).splitlines()[0] if str(err) else ""
        click.echo(f"internal error: {type(err).__name__}: {first} (run with --debug for the traceback)", err=True)
        ctx.exit(EXIT_INTERNAL)
    finally:
        if main_thread:
            signal.signal(signal.SIGTERM, previous)
            if previous_int is not None:
                signal.signal(signal.SIGINT, previous_int)
    if not root.get("quiet"):
        click.echo(_summary_text(summary), err=True)
    ctx.exit(summary.exit_code)


def _in_main_thread() -> bool:
    import threading

    return threading.current_thread() is threading.main_thread()


def _summary_text(summary: BatchSummary) -> str:
    failed = summary.failed
    text = (
        f"batch: {summary.n_inputs} input(s): {summary.n_ok} ok ({summary.n_skipped} already done), "
        f"{len(failed)} failed, in {summary.elapsed_s:.1f} s; index {summary.index_path}"
    )
    if summary.interrupted:
        missing = summary.n_inputs - summary.n_skipped - summary.n_processed
        text += f"\ninterrupted: {missing} input(s) not run; run the same command again to resume"
    return text
