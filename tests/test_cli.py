import json

import numpy as np
import pytest
import yaml
from click.testing import CliRunner

from conftest import SAMPLES
from geograspevo.cli import main
from geograspevo.output import validate

SAMPLE = SAMPLES / "synthetic_tabletop"


@pytest.fixture
def runner():
    return CliRunner()


def test_help_and_version(runner):
    result = runner.invoke(main, ["--help"])
    assert result.exit_code == 0 and "detect" in result.output and "Exit codes" in result.output
    assert runner.invoke(main, ["--version"]).exit_code == 0


def test_detect_sample_to_file(runner, tmp_path):
    out = tmp_path / "g.json"
    result = runner.invoke(main, ["detect", str(SAMPLE), "-g", "robotiq-3f", "-o", str(out)])
    assert result.exit_code == 0, result.output
    data = json.loads(out.read_text())
    validate(data)
    assert data["gripper"]["name"] == "robotiq-3f" and data["gripper"]["n_fingers"] == 3
    assert data["input"]["kind"] == "rgbd"
    # A rendered frame has no mixed pixels: the sensor test's counts, and the usual path.
    mixed = data["input"]["mixed_pixels"]
    assert mixed["bridged"] < 500 and mixed["clustered_without"] is False
    assert len(data["objects"]) == 4
    ok = [o for o in data["objects"] if o["grasps"]]
    assert len(ok) >= 3
    for obj in ok:
        assert all(len(g["contacts"]) == 3 for g in obj["grasps"])
    assert "object 0" in result.stderr


def test_detect_depth_with_explicit_files_to_stdout(runner):
    result = runner.invoke(
        main,
        ["detect", str(SAMPLE / "depth.png"), "--color", str(SAMPLE / "color.png"), "--intrinsics", str(SAMPLE / "intrinsics.json"), "-g", "allegro", "--no-timing"],
    )
    assert result.exit_code == 0, result.output
    data = json.loads(result.stdout)
    validate(data)
    assert data["timing_ms"] is None
    again = runner.invoke(
        main,
        ["detect", str(SAMPLE / "depth.png"), "--color", str(SAMPLE / "color.png"), "--intrinsics", str(SAMPLE / "intrinsics.json"), "-g", "allegro", "--no-timing"],
    )
    assert again.stdout == result.stdout  # byte-identical


def test_weights_and_box_options(runner):
    result = runner.invoke(main, ["-q", "detect", str(SAMPLE), "--weights", "antipodality=3,linearity=0", "--box", "-0.4,0.4,-0.4,0.4,0.2,1.2"])
    assert result.exit_code == 0, result.output
    data = json.loads(result.stdout)
    assert data["params"]["weights"]["antipodality"] == 3 and data["params"]["weights"]["linearity"] == 0
    bad = runner.invoke(main, ["detect", str(SAMPLE), "--weights", "speed=3"])
    assert bad.exit_code == 2 and "speed" in bad.output


@pytest.mark.parametrize(
    "args, message",
    [
        (["detect", "missing.ply"], "missing.ply: no such file"),
        (["detect", "{sample}", "-g", "nope"], "unknown gripper 'nope'"),
        (["detect", "{sample}/depth.png"], "needs camera intrinsics"),
        (["detect", "{sample}", "-o", "/nonexistent/dir/out.json"], "output folder does not exist"),
        (["grippers", "show", "nope"], "unknown gripper"),
    ],
)
def test_errors_are_one_line_with_exit_code_2(runner, args, message):
    args = [a.format(sample=SAMPLE) for a in args]
    result = runner.invoke(main, args)
    assert result.exit_code == 2, result.output
    assert message in result.stderr
    assert "Traceback" not in result.output
    assert len(result.stderr.strip().splitlines()) == 1


def test_failed_run_leaves_no_output(runner, tmp_path):
    out = tmp_path / "out.json"
    bad = tmp_path / "bad.pcd"
    bad.write_text("garbage\n")
    result = runner.invoke(main, ["detect", str(bad), "-o", str(out)])
    assert result.exit_code == 2
    assert not out.exists() and list(tmp_path.iterdir()) == [bad]


def test_empty_and_nan_clouds(runner, tmp_path):
    nan = tmp_path / "nan.npy"
    np.save(nan, np.full((100, 3), np.nan))
    result = runner.invoke(main, ["detect", str(nan)])
    assert result.exit_code == 2 and "no finite points" in result.stderr


def test_grippers_list_show_validate(runner, tmp_path):
    listing = runner.invoke(main, ["grippers"])
    assert listing.exit_code == 0 and "paper-3f" in listing.output and "shadow" in listing.output
    shown = runner.invoke(main, ["grippers", "show", "robotiq-3f"])
    assert shown.exit_code == 0
    data = yaml.safe_load(shown.output)
    assert data["name"] == "robotiq-3f" and data["friction"] > 0
    good = tmp_path / "hand.yaml"
    good.write_text(shown.output)
    assert runner.invoke(main, ["grippers", "validate", str(good)]).exit_code == 0
    bad = tmp_path / "bad.yaml"
    bad.write_text(shown.output.replace("tip_size_mm", "tip_mm"))
    res = runner.invoke(main, ["grippers", "validate", str(bad)])
    assert res.exit_code == 2 and "tip_mm: unknown key" in res.stderr


def test_evaluate_command_small(runner, tmp_path, shared_data):
    out = tmp_path / "eval"
    result = runner.invoke(main, ["-q", "evaluate", "--meshes", str(shared_data / "meshes"), "--osd", str(shared_data / "clouds" / "osd_learn0.pcd"), "-g", "robotiq-2f-85", "-n", "1", "--no-baselines", "-o", str(out)])
    assert result.exit_code == 0, result.output
    report = (out / "report.md").read_text()
    assert "FC executed" in report and "Segmentation" in report
    assert (out / "grasps.csv").exists() and (out / "segmentation.csv").exists()
    import csv

    (row,) = list(csv.DictReader((out / "segmentation.csv").open()))
    assert 0.95 <= float(row["iou_min"]) <= float(row["iou_mean"]) <= 1.0  # learn0's two objects, feet included


def test_evaluate_needs_an_input(runner, tmp_path):
    result = runner.invoke(main, ["evaluate", "-o", str(tmp_path / "x")])
    assert result.exit_code == 2 and "--meshes" in result.output
    result = runner.invoke(main, ["evaluate", "--meshes", str(tmp_path / "nope"), "-o", str(tmp_path / "x")])
    assert result.exit_code == 2 and "no such folder" in result.stderr


def test_no_split_gives_plain_euclidean_clusters(runner, tmp_path, rng):
    """A can standing on a box, on a table: two objects by default, one cluster with --no-split."""
    from test_cluster import TOUCHING, _box, _view

    points, _, _ = _view([_box(-0.4, 0.4, -0.3, 0.4, -0.02, 0.0)] + TOUCHING["can on a box"], rng, azimuth_deg=-60)
    cloud = tmp_path / "scene.npy"
    np.save(cloud, points)
    counts = {}
    for flag in ([], ["--no-split"]):
        result = runner.invoke(main, ["detect", str(cloud), "--no-timing", *flag])
        assert result.exit_code == 0, result.output
        counts[bool(flag)] = len(json.loads(result.stdout)["objects"])
    assert counts == {False: 2, True: 1}
    result = runner.invoke(main, ["batch", str(cloud), "-o", str(tmp_path / "out"), "-j", "0", "--no-split"])
    assert result.exit_code == 0, result.output
    (written,) = [p for p in (tmp_path / "out").glob("*.json")]
    assert len(json.loads(written.read_text())["objects"]) == 1


def test_keep_mixed_pixels_reaches_detect(runner):
    """The flag reaches detect() (the JSON says which). On the synthetic sample every object
    gets a grasp, so no cluster is clustered again either way: the same objects (the retry
    itself: tests/test_pipeline.py)."""
    counts = {}
    for flag in ([], ["--keep-mixed-pixels"]):
        result = runner.invoke(main, ["detect", str(SAMPLE), "--no-timing", *flag])
        assert result.exit_code == 0, result.output
        data = json.loads(result.stdout)
        assert data["params"]["veil"]["enabled"] is not bool(flag)
        counts[bool(flag)] = [o["n_points"] for o in data["objects"]]
    assert counts[False] == counts[True]
