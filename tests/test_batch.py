"""geograspevo batch: folders, globs and manifests to one JSON per input plus index.jsonl."""

import json
import os
import signal
import subprocess
import sys
import time
from concurrent.futures import Future
from concurrent.futures.process import BrokenProcessPool
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner
from conftest import REPO, SAMPLES, tabletop_scene

from geograspevo import batch
from geograspevo.batch import BatchJob, find_jobs, format_progress, output_name, read_index, read_manifest, run_batch
from geograspevo.cli import main
from geograspevo.errors import ConfigError, InputError

N_GOOD = 6
CORRUPT = "scene_03_corrupt.pcd"  # in the middle of the good ones


def write_ply(path: Path, points: np.ndarray) -> None:
    properties = "".join(f"property float {axis}\n" for axis in "xyz")
    header = f"ply\nformat ascii 1.0\nelement vertex {len(points)}\n{properties}end_header\n"
    path.write_text(header + "\n".join(f"{x:.6f} {y:.6f} {z:.6f}" for x, y, z in points) + "\n")


LAYOUT = ["scene_00.npy", "scene_01.ply", "scene_02.npy", CORRUPT, "scene_04.ply", "scene_06.ply", "sub/scene_05.npy"]


def make_inputs(folder: Path) -> Path:
    """Six small tabletop clouds (.npy and .ply, one in a subfolder), one corrupt PCD and a README."""
    kinds = [("box", "cylinder"), ("cylinder",), ("box",)]
    for i, name in enumerate(n for n in LAYOUT if n != CORRUPT):
        path = folder / name
        path.parent.mkdir(parents=True, exist_ok=True)
        points, _ = tabletop_scene(np.random.default_rng(i), objects=kinds[i % 3], spacing=0.006)
        if path.suffix == ".ply":
            write_ply(path, points)
        else:
            np.save(path, points)
    (folder / CORRUPT).write_bytes(b"# .PCD v0.7\nthis is not a point cloud\n")
    (folder / "README.txt").write_text("not an input\n")
    return folder


@pytest.fixture(scope="module")
def inputs(tmp_path_factory) -> Path:
    return make_inputs(tmp_path_factory.mktemp("batch") / "in")


@pytest.fixture(scope="module")
def reference(inputs, tmp_path_factory):
    """One run with 2 local worker processes through the CLI, --no-timing: (outdir, result)."""
    out = tmp_path_factory.mktemp("ref") / "out"
    result = CliRunner().invoke(main, ["batch", str(inputs), "-o", str(out), "-j", "2", "--no-timing"])
    return out, result


def json_files(folder: Path) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in sorted(folder.glob("*.json"))}


def test_help_imports_no_numpy_open3d_or_dask():
    heavy = ("numpy", "open3d", "dask", "distributed")
    code = f"import sys, geograspevo.cli; print(sorted(m for m in {heavy!r} if m in sys.modules))"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "[]"
    assert "batch" in CliRunner().invoke(main, ["--help"]).output


@pytest.mark.parametrize(
    "source, name",
    [
        ("scans/a.pcd", "scans__a.pcd.json"),
        ("./scans/a.pcd", "scans__a.pcd.json"),
        ("/data/s1/", "data__s1.json"),
        ("../x/depth.png", "up__x__depth.png.json"),
        ("a.npy", "a.npy.json"),
    ],
)
def test_output_name_is_the_path_as_written(source, name):
    assert output_name(source) == name


def test_find_jobs_scans_folders_in_order(tmp_path, inputs):
    jobs = find_jobs([str(inputs)])
    assert [Path(j.source).relative_to(inputs).as_posix() for j in jobs] == LAYOUT  # sorted, folder by folder
    # a folder holding a depth image is one RGB-D scene; patterns select files instead
    rgbd = tmp_path / "rgbd" / "scene_a"
    rgbd.mkdir(parents=True)
    for f in ("depth.png", "color.png", "intrinsics.json"):
        (rgbd / f).write_bytes(b"x")
    (tmp_path / "rgbd" / "loose.pcd").write_bytes(b"x")
    assert [j.source for j in find_jobs([str(tmp_path / "rgbd")])] == [str(tmp_path / "rgbd" / "loose.pcd"), str(rgbd)]
    assert [j.source for j in find_jobs([str(rgbd)])] == [str(rgbd)]
    assert [Path(j.source).name for j in find_jobs([str(inputs)], patterns=["*.ply"])] == [
        "scene_01.ply",
        "scene_04.ply",
        "scene_06.ply",
    ]
    # globs, duplicates, missing inputs
    globbed = find_jobs([str(inputs / "**" / "*.npy"), str(inputs / "scene_00.npy")])
    assert [Path(j.source).name for j in globbed] == ["scene_00.npy", "scene_02.npy", "scene_05.npy"]
    with pytest.raises(InputError, match="no such file or folder"):
        find_jobs([str(tmp_path / "missing.pcd")])
    with pytest.raises(InputError, match="matches nothing"):
        find_jobs([str(tmp_path / "*.nothing")])


def test_read_manifest_csv_and_jsonl(tmp_path):
    (tmp_path / "m.csv").write_text(
        "path,color,intrinsics,depth_unit_m\na.pcd,,,\nrgbd/depth.png,rgbd/color.png,cam.json,0.001\n\n"
    )
    jobs = read_manifest(tmp_path / "m.csv")
    assert jobs == (
        BatchJob(str(tmp_path / "a.pcd")),
        BatchJob(str(tmp_path / "rgbd/depth.png"), str(tmp_path / "rgbd/color.png"), str(tmp_path / "cam.json"), 0.001),
    )
    (tmp_path / "m.jsonl").write_text('{"cloud": "a.pcd"}\n\n{"depth": "/abs/d.png", "intrinsics": "cam.json"}\n')
    assert read_manifest(tmp_path / "m.jsonl") == (
        BatchJob(str(tmp_path / "a.pcd")),
        BatchJob("/abs/d.png", intrinsics=str(tmp_path / "cam.json")),
    )


@pytest.mark.parametrize(
    "name, text, message",
    [
        ("bad.csv", "path,colour\na.pcd,c.png\n", "line 2: unknown column 'colour'"),
        ("bad.csv", "path,cloud\na.pcd,b.pcd\n", "exactly one of path, cloud, depth, got 2"),
        ("bad.csv", "color\nc.png\n", "exactly one of path, cloud, depth, got 0"),
        ("bad.csv", "path,depth_unit_m\na.png,mm\n", "depth_unit_m: expected a number"),
        ("bad.csv", "path\na.pcd,extra\n", "more values than columns"),
        ("bad.jsonl", '{"path": "a.pcd"}\n{"path": \n', "line 2: not JSON"),
        ("bad.jsonl", '["a.pcd"]\n', "expected a JSON object"),
        ("bad.jsonl", '{"path": 3}\n', "expected a path string"),
        ("bad.txt", "a.pcd\n", "unknown manifest type"),
        ("bad.csv", "path,depth_unit_m\na.png,inf\n", "depth_unit_m must be a positive finite number"),
        ("bad.jsonl", '{"path": "a.png", "depth_unit_m": true}\n', "depth_unit_m: expected a number, got True"),
        ("bad.jsonl", "[" * 100_000 + "]" * 100_000 + "\n", "line 1: not JSON \\(nested too deeply\\)"),
        ("bad.csv", "path\n" + "a" * 200_000 + "\n", "not a readable CSV manifest: field larger than field limit"),
        ("bad.jsonl", '{"path": "a\\u0000b.pcd"}\n', "line 1: path: the path holds a NUL byte"),
    ],
)
def test_read_manifest_rejects_bad_rows(tmp_path, name, text, message):
    (tmp_path / name).write_text(text)
    with pytest.raises(ConfigError, match=message):
        read_manifest(tmp_path / name)


def test_format_progress():
    assert format_progress(0, 10, 0, 0.0, width=10) == "[----------] 0/10  0:00  0.0/s  ETA --:--"
    assert format_progress(5, 10, 1, 2.0, width=10) == "[#####-----] 5/10  0:02  2.5/s  ETA 0:02  1 failed"
    assert format_progress(1, 7201, 0, 1.0, width=4).endswith("1.0/s  ETA 2:00:00")


def test_batch_cli_one_json_per_input_and_the_corrupt_one_recorded(reference, inputs):
    out, result = reference
    assert result.exit_code == 2, result.output  # an input failed
    assert "1 failed" in result.stderr and CORRUPT in result.stderr
    files = json_files(out)
    assert len(files) == N_GOOD and output_name(str(inputs / CORRUPT)) not in files
    records = read_index(out / "index.jsonl")
    assert [r.input for r in records] == [j.source for j in find_jobs([str(inputs)])]  # input order
    bad = [r for r in records if r.status != "ok"]
    assert len(bad) == 1 and bad[0].input.endswith(CORRUPT) and "not a PCD file" in bad[0].error
    for r in records:
        if r.status == "ok":
            data = json.loads(files[r.output])
            assert data["timing_ms"] is None and r.ms is None
            assert r.n_objects == len(data["objects"]) >= 1 and r.n_grasped >= 1
            assert data["input"]["path"] == os.path.abspath(r.input)
    assert not [p for p in out.iterdir() if p.name.startswith(".")]  # no temporary file left


def test_one_worker_gives_the_same_bytes_as_two(reference, inputs, tmp_path):
    out, _ = reference
    summary = run_batch(find_jobs([str(inputs)]), tmp_path / "one", workers=1, timing=False)
    assert summary.exit_code == 2 and summary.n_processed == N_GOOD + 1
    assert json_files(tmp_path / "one") == json_files(out)
    assert (tmp_path / "one" / "index.jsonl").read_bytes() == (out / "index.jsonl").read_bytes()


def test_resume_skips_finished_inputs(inputs, tmp_path):
    out = tmp_path / "out"
    jobs = find_jobs([str(inputs)])
    first = run_batch(jobs, out, workers=0)
    assert first.n_processed == N_GOOD + 1 and len(first.failed) == 1
    mtimes = {p.name: p.stat().st_mtime_ns for p in out.glob("*.json")}
    ms = {r.output: r.ms for r in first.records}

    again = run_batch(jobs, out, workers=0)
    assert again.n_skipped == N_GOOD and again.n_processed == 1  # only the failed input is retried
    assert {p.name: p.stat().st_mtime_ns for p in out.glob("*.json")} == mtimes
    assert {r.output: r.ms for r in again.records if r.status == "ok"} == {k: v for k, v in ms.items() if v is not None}
    assert len(read_index(out / "index.jsonl")) == N_GOOD + 1  # rewritten without repeats

    # a run killed mid-way: one output missing, a temporary file, a truncated index line
    victim = jobs[1].output
    (out / victim).unlink()
    (out / f".{victim}.abc123.tmp").write_bytes(b'{"schema_ver')
    text = (out / "index.jsonl").read_bytes()
    (out / "index.jsonl").write_bytes(text + text.splitlines()[0][:40])
    third = run_batch(jobs, out, workers=0)
    assert third.n_processed == 2 and third.n_skipped == N_GOOD - 1  # the victim and the failed one
    assert (out / victim).is_file() and not (out / f".{victim}.abc123.tmp").exists()
    assert [r.output for r in read_index(out / "index.jsonl")] == [j.output for j in jobs]

    # other settings: nothing is skipped; --overwrite recomputes valid outputs too
    assert run_batch(jobs, out, seed=1, workers=0).n_skipped == 0
    assert run_batch(jobs, out, seed=1, workers=0).n_skipped == N_GOOD
    assert run_batch(jobs, out, seed=1, workers=0, overwrite=True).n_skipped == 0


def test_an_interrupted_run_keeps_finished_outputs_and_resumes(inputs, tmp_path):
    class StopAfter(batch._LogReporter):
        def __init__(self, n):
            self.n = n

        def update(self, record):
            self.n -= 1
            if self.n == 0:
                raise KeyboardInterrupt

    out = tmp_path / "out"
    jobs = find_jobs([str(inputs)])
    summary = run_batch(jobs, out, workers=0, reporter=StopAfter(2))
    assert summary.interrupted and summary.exit_code == 130
    assert 2 <= len(summary.records) < len(jobs)
    lines = (out / "index.jsonl").read_text().splitlines()
    assert len(lines) == len(summary.records) and all(json.loads(line) for line in lines)
    for r in summary.records:
        assert r.status == "error" or json.loads((out / r.output).read_bytes())["objects"]
    assert not [p for p in out.iterdir() if p.name.startswith(".")]
    rest = run_batch(jobs, out, workers=0)
    assert rest.n_skipped == sum(r.status == "ok" for r in summary.records)
    assert len(rest.records) == len(jobs) and not rest.interrupted


def test_a_dead_worker_process_fails_its_inputs_and_the_run_goes_on():
    """A crash in native code kills the pool: the jobs in flight are recorded, the pool restarted."""

    class CrashingBackend:
        """Jobs finish one loop turn after they start; crash.pcd breaks the pool with every job in flight."""

        local = True

        def __init__(self):
            self.restarts, self.pending = 0, []

        def capacity(self):
            for fut in self.pending:
                fut.set_result(batch._Outcome("ok", None, 1, 1, None))
            self.pending = []
            return 2

        def submit(self, job, *args):
            fut = Future()
            self.pending.append(fut)
            if job.source.endswith("crash.pcd"):
                for f in self.pending:
                    f.set_exception(BrokenProcessPool("a child process terminated abruptly"))
                self.pending = []
            return fut

        def restart(self):
            self.restarts += 1

    jobs = [BatchJob(f"{name}.pcd") for name in ("a", "crash", "b", "c")]
    seen = {}
    backend = CrashingBackend()
    interrupted = batch._drive(
        backend, jobs, lambda job: (), lambda job, o: seen.setdefault(job.source, o), batch._LogReporter()
    )
    assert not interrupted and backend.restarts == 1
    assert [seen[j.source].status for j in jobs] == ["error", "error", "ok", "ok"]  # a was in flight beside the crash
    assert "worker process died" in seen["crash.pcd"].error

    class AlwaysCrashing(CrashingBackend):
        def submit(self, job, *args):
            return super().submit(BatchJob("crash.pcd"))

    backend = AlwaysCrashing()
    with pytest.raises(RuntimeError, match="died 3 times in a row"):
        batch._drive(backend, jobs * 3, lambda job: (), lambda job, o: None, batch._LogReporter())
    assert backend.restarts == 2



def test_ctrl_c_while_a_finished_job_is_handed_on_loses_no_record():
    """A Ctrl-C that lands while a finished job's outcome is being recorded (its output is
    written, its index line not yet) must not lose it: the job is handed on again. Before,
    it was already out of the running set, and a real interrupted run could end with one
    output more than index lines."""

    class DoneBackend:
        """Every job is finished when submitted."""

        local = True

        def capacity(self):
            return 2

        def submit(self, job, *args):
            fut = Future()
            fut.set_result(batch._Outcome("ok", None, 1, 1, None))
            return fut

    calls = []

    def on_outcome(job, outcome):
        calls.append(job.source)
        if len(calls) == 1:
            raise KeyboardInterrupt  # the Ctrl-C, inside the first hand-on

    jobs = [BatchJob(f"{name}.pcd") for name in ("a", "b", "c")]
    interrupted = batch._drive(DoneBackend(), jobs, lambda job: (), on_outcome, batch._LogReporter())
    assert interrupted
    first = calls[0]
    assert calls.count(first) == 2  # handed on again after the interrupt
    assert "c.pcd" not in calls  # not submitted after the interrupt


def test_manifests_csv_and_jsonl_with_an_rgbd_scene(inputs, tmp_path):
    sample = SAMPLES / "synthetic_tabletop"
    (tmp_path / "m.csv").write_text(
        f"path,color,intrinsics\n{sample / 'depth.png'},{sample / 'color.png'},{sample / 'intrinsics.json'}\n"
    )
    (tmp_path / "m.jsonl").write_text(json.dumps({"cloud": str(inputs / "scene_00.npy")}) + "\n")
    out = tmp_path / "out"
    result = CliRunner().invoke(
        main,
        [
            "-q",
            "batch",
            "-m",
            str(tmp_path / "m.csv"),
            "--manifest",
            str(tmp_path / "m.jsonl"),
            "-o",
            str(out),
            "-j",
            "0",
            "-g",
            "robotiq-3f",
            "-k",
            "2",
        ],
    )
    assert result.exit_code == 0, result.output
    records = read_index(out / "index.jsonl")
    assert [r.status for r in records] == ["ok", "ok"]
    assert records[0].color == str(sample / "color.png") and records[0].intrinsics == str(sample / "intrinsics.json")
    rgbd = json.loads((out / records[0].output).read_text())
    assert rgbd["input"]["kind"] == "rgbd" and rgbd["gripper"]["name"] == "robotiq-3f" and rgbd["params"]["top_k"] == 2
    assert len(rgbd["objects"]) == 4


@pytest.mark.parametrize(
    "args, message",
    [
        (["batch", "-o", "{tmp}/o"], "give INPUTS or --manifest"),
        (["batch", "{tmp}/missing", "-o", "{tmp}/o"], "missing: no such file or folder"),
        (["batch", "{inputs}", "-o", "{tmp}/o", "-g", "nope"], "unknown gripper 'nope'"),
        (["batch", "{inputs}", "-o", "{tmp}/o", "-j", "2", "--scheduler", "tcp://127.0.0.1:1"], "exclude each other"),
        (["batch", "{tmp}/c", "-o", "{tmp}/o"], "same output name"),
        (["batch", "{inputs}", "-o", "{inputs}/scene_00.npy"], "is a file"),
    ],
)
def test_usage_errors_exit_2_before_any_job(inputs, tmp_path, args, message):
    (tmp_path / "c" / "a").mkdir(parents=True)
    for name in ("a__b.npy", "a/b.npy"):  # both give c__a__b.npy.json
        np.save(tmp_path / "c" / name, np.zeros((10, 3)))
    result = CliRunner().invoke(main, [a.format(tmp=tmp_path, inputs=inputs) for a in args])
    assert result.exit_code == 2, result.output
    assert message in result.output
    assert not (tmp_path / "o" / "index.jsonl").exists()


def test_same_output_name_from_different_spellings_is_caught(tmp_path):
    with pytest.raises(InputError, match="same output name"):
        run_batch([BatchJob("a/b.pcd"), BatchJob("a__b.pcd")], tmp_path / "o")


def test_a_second_run_into_the_same_folder_is_refused(inputs, tmp_path):
    fcntl = pytest.importorskip("fcntl")
    out = tmp_path / "out"
    out.mkdir()
    with open(out / "index.jsonl", "ab") as fh:
        fcntl.flock(fh.fileno(), fcntl.LOCK_EX)
        with pytest.raises(InputError, match="another geograspevo batch"):
            run_batch(find_jobs([str(inputs / "scene_00.npy")]), out, workers=0)


def _start_batch(inputs: Path, out: Path) -> subprocess.Popen:
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(REPO), os.environ.get("PYTHONPATH", "")]))
    return subprocess.Popen(
        [sys.executable, "-m", "geograspevo.cli", "batch", str(inputs), "-o", str(out), "-j", "2", "--no-timing"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        env=env,
        start_new_session=True,  # its own process group, like a shell job: the signal reaches the workers too
        # an ignored SIGINT is inherited across exec; whatever earlier tests did to this process,
        # the batch starts as a shell would start it
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
    )


def _wait_for_lines(path: Path, n: int, proc: subprocess.Popen, timeout_s: float = 60.0) -> None:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline and proc.poll() is None:
        if path.is_file() and path.read_bytes().count(b"\n") >= n:
            return
        time.sleep(0.02)
    raise AssertionError(f"the batch did not write {n} index lines in time (exit code {proc.poll()})")


N_MANY = 120


@pytest.fixture(scope="module")
def many_inputs(tmp_path_factory) -> Path:
    """120 small clouds: enough for a run with 2 workers to outlast the signal by seconds."""
    folder = tmp_path_factory.mktemp("many")
    base = [tabletop_scene(np.random.default_rng(i), objects=("box", "cylinder"), spacing=0.006)[0] for i in range(4)]
    for i in range(N_MANY):
        np.save(folder / f"s{i:02d}.npy", base[i % 4] + [0.0, 0.0, 0.001 * i])
    return folder


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGKILL], ids=["ctrl-c", "kill-9"])
def test_a_real_interrupt_or_kill_leaves_no_partial_file_and_resume_finishes(many_inputs, tmp_path, sig):
    out = tmp_path / "out"
    proc = _start_batch(many_inputs, out)
    try:
        _wait_for_lines(out / "index.jsonl", 3, proc)
        os.killpg(proc.pid, sig)
        code = proc.wait(timeout=60)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
        proc.stdout.close()
        proc.stderr.close()
    assert code == (130 if sig == signal.SIGINT else -signal.SIGKILL)
    finished = sorted(out.glob("*.json"))
    assert 3 <= len(finished) < N_MANY
    for path in finished:  # every output there is whole
        assert json.loads(path.read_bytes())["schema_version"]
    if sig == signal.SIGINT:  # stopped cleanly: no temporary file, an index line per output
        assert not [p for p in out.iterdir() if p.name.startswith(".")]
        assert len(read_index(out / "index.jsonl")) == len(finished)
    result = CliRunner().invoke(main, ["batch", str(many_inputs), "-o", str(out), "-j", "2", "--no-timing"])
    assert result.exit_code == 0, result.output
    assert f"({len(finished)} already done)" in result.stderr
    assert len(list(out.glob("*.json"))) == N_MANY and not [p for p in out.iterdir() if p.name.startswith(".")]
    assert [r.status for r in read_index(out / "index.jsonl")] == ["ok"] * N_MANY


def test_dask_local_cluster_gives_the_same_outputs(inputs, reference, tmp_path):
    distributed = pytest.importorskip(
        "distributed", reason="dask[distributed] is not installed (pip install 'geograspevo[dask]')"
    )
    out = tmp_path / "out"
    with distributed.LocalCluster(
        n_workers=1, threads_per_worker=1, processes=False, protocol="tcp://", host="127.0.0.1", dashboard_address=":0"
    ) as cluster:
        address = cluster.scheduler_address
        assert address.startswith("tcp://127.0.0.1:")
        result = CliRunner().invoke(main, ["batch", str(inputs), "-o", str(out), "--scheduler", address, "--no-timing"])
        assert result.exit_code == 2, result.output
        assert json_files(out) == json_files(reference[0])
        assert (out / "index.jsonl").read_bytes() == (reference[0] / "index.jsonl").read_bytes()
        # resume through the cluster too; and a connected Client works from the Python API
        with distributed.Client(address) as client:
            again = run_batch(find_jobs([str(inputs)]), out, scheduler=client, timing=False)
        assert again.n_skipped == N_GOOD and again.n_processed == 1


def test_an_unreachable_scheduler_is_a_one_line_error(inputs, tmp_path, monkeypatch):
    pytest.importorskip("distributed")
    monkeypatch.setattr(batch, "_CONNECT_TIMEOUT_S", 1)
    result = CliRunner().invoke(
        main, ["batch", str(inputs), "-o", str(tmp_path / "o"), "--scheduler", "tcp://127.0.0.1:9"]
    )
    assert result.exit_code == 2 and "cannot connect to the Dask scheduler tcp://127.0.0.1:9" in result.output
    assert not (tmp_path / "o").exists()  # nothing ran: no folder left behind
    for address, message in (("no-such-host.invalid:8786", "unknown host"), ("tcp://127.0.0.1:99999", "Port out of range"), ("notaurl", "no port")):
        result = CliRunner().invoke(main, ["batch", str(inputs), "-o", str(tmp_path / "o"), "--scheduler", address])
        assert result.exit_code == 2 and message in result.output, result.output


def test_workers_exit_when_the_batch_process_is_killed_alone(many_inputs, tmp_path):
    # SIGKILL (or the OOM killer) on the main process only: it cannot stop its workers, which
    # must notice that their parent is gone instead of waiting for jobs for ever.
    out = tmp_path / "out"
    proc = _start_batch(many_inputs, out)
    try:
        _wait_for_lines(out / "index.jsonl", 2, proc)
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait(timeout=60)
        deadline = time.monotonic() + 20.0
        while time.monotonic() < deadline:
            try:
                os.killpg(proc.pid, 0)  # any process left in the run's process group?
            except ProcessLookupError:
                break
            time.sleep(0.2)
        else:
            raise AssertionError("worker processes outlived the killed batch process by 20 s")
    finally:
        try:
            os.killpg(proc.pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
        proc.stdout.close()
        proc.stderr.close()


def test_an_empty_manifest_or_a_folder_as_manifest_is_named(tmp_path):
    (tmp_path / "m.csv").write_text("path,color\n")
    result = CliRunner().invoke(main, ["batch", "-m", str(tmp_path / "m.csv"), "-o", str(tmp_path / "out")])
    assert result.exit_code == 2 and "m.csv: the manifest lists no inputs" in result.stderr
    result = CliRunner().invoke(main, ["batch", "-m", str(tmp_path), "-o", str(tmp_path / "out")])
    assert result.exit_code == 2 and "is a folder" in result.stderr
