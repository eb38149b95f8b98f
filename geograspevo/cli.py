"""The ``geograspevo`` command line. Thin: it parses, calls the library, and formats."""

from __future__ import annotations

import functools
import json
import logging
import math
import os
import sys
from pathlib import Path

# One thread per BLAS/OpenMP pool unless the user says otherwise: the arrays here are small and
# multithreaded kernels made detect 2.5 to 4 times slower on 2 cores (results are identical).
# Set before numpy is first imported (this module imports only click at the top).
for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import click  # noqa: E402

from .errors import EXIT_INTERNAL, GeoGraspError  # noqa: E402

log = logging.getLogger("geograspevo")

_TERMS = ("antipodality", "curvature", "perpendicularity", "distance", "linearity")


def _setup_logging(verbose: int, quiet: bool) -> None:
    level = logging.WARNING if quiet else (logging.INFO if verbose == 1 else logging.DEBUG if verbose > 1 else logging.WARNING)
    handler = logging.StreamHandler(sys.stderr)
    handler.setFormatter(logging.Formatter("%(levelname)s: %(message)s"))
    root = logging.getLogger("geograspevo")
    root.handlers[:] = [handler]
    root.setLevel(level)
    # Python warnings from numpy or scipy (an empty text file, a NaN in a product) are for -vv:
    # they would break the one-line error and say nothing the error does not.
    logging.captureWarnings(True)
    py_warnings = logging.getLogger("py.warnings")
    py_warnings.handlers[:] = [handler]
    py_warnings.propagate = False
    py_warnings.setLevel(logging.WARNING if verbose > 1 else logging.CRITICAL)


class _OneLineErrors(click.Group):
    """A group whose usage errors (unknown option, bad value) are one line on stderr, exit 2."""

    def main(self, args=None, prog_name=None, complete_var=None, standalone_mode=True, **extra):
        if not standalone_mode:
            return super().main(args, prog_name, complete_var, standalone_mode=False, **extra)
        try:
            code = super().main(args, prog_name, complete_var, standalone_mode=False, **extra)
        except getattr(click.exceptions, "NoArgsIsHelpError", ()) as err:  # no command: the help
            err.show()
            sys.exit(err.exit_code)
        except click.UsageError as err:
            where = f" (see: {err.ctx.command_path} --help)" if err.ctx is not None else ""
            click.echo(f"error: {err.format_message()}{where}", err=True)
            sys.exit(err.exit_code)
        except click.ClickException as err:
            click.echo(f"error: {err.format_message()}", err=True)
            sys.exit(err.exit_code)
        except click.Abort:
            click.echo("interrupted", err=True)
            sys.exit(130)
        sys.exit(code if isinstance(code, int) else 0)


def _guarded(func):
    """Turn our errors into one line on stderr and an exit code; tracebacks only with --debug."""

    @functools.wraps(func)
    def wrapper(*args, **kwargs):
        ctx = click.get_current_context()
        debug = (ctx.find_root().obj or {}).get("debug", False)
        try:
            return func(*args, **kwargs)
        except GeoGraspError as err:
            if debug:
                raise
            click.echo(f"error: {err}", err=True)
            sys.exit(err.exit_code)
        except (click.exceptions.Exit, click.ClickException, click.Abort, SystemExit):
            raise
        except KeyboardInterrupt:
            click.echo("interrupted", err=True)
            sys.exit(130)
        except MemoryError:
            click.echo("error: out of memory (try a smaller cloud or a tighter --box)", err=True)
            sys.exit(EXIT_INTERNAL)
        except Exception as err:  # noqa: BLE001 - the last line of defence of a CLI
            if debug:
                raise
            first = str(err).splitlines()[0] if str(err) else ""
            click.echo(f"internal error: {type(err).__name__}: {first} (run with --debug for the traceback)", err=True)
            sys.exit(EXIT_INTERNAL)

    return wrapper


@click.group(cls=_OneLineErrors, context_settings={"help_option_names": ["-h", "--help"]})
@click.option("-v", "--verbose", count=True, help="More log output (-vv for debug).")
@click.option("-q", "--quiet", is_flag=True, help="Only errors.")
@click.option("--debug", is_flag=True, help="Show tracebacks instead of one-line errors.")
@click.version_option(package_name="geograspevo")
@click.pass_context
def main(ctx: click.Context, verbose: int, quiet: bool, debug: bool) -> None:
    """GeoGraspEvo: grasping points for 2- to 5-finger grippers from one RGB-D view or point cloud.

    \b
    Exit codes: 0 success, 2 invalid input, configuration or usage, 3 internal error.
    """
    ctx.ensure_object(dict)
    ctx.obj["debug"] = debug
    ctx.obj["quiet"] = quiet
    _setup_logging(verbose, quiet)


def _parse_floats(text: str, n: int, what: str) -> list[float]:
    try:
        values = [float(v) for v in text.split(",")]
    except ValueError:
        raise click.BadParameter(f"expected {n} comma-separated numbers for {what}, got {text!r}") from None
    if not all(math.isfinite(v) for v in values):
        raise click.BadParameter(f"expected finite numbers for {what}, got {text!r}")
    if len(values) != n:
        raise click.BadParameter(f"expected {n} comma-separated numbers for {what}, got {len(values)}")
    return values


def _parse_weights(text: str):
    from .params import RankingWeights

    values = {}
    for item in text.split(","):
        key, sep, value = item.partition("=")
        key = key.strip()
        if not sep or key not in _TERMS:
            raise click.BadParameter(f"expected NAME=VALUE with NAME in {', '.join(_TERMS)}, got {item!r}")
        try:
            values[key] = float(value)
        except ValueError:
            raise click.BadParameter(f"weight {key}: {value!r} is not a number") from None
        if not math.isfinite(values[key]):
            raise click.BadParameter(f"weight {key}: {value!r} is not a finite number")
    return values, RankingWeights


def _summary(result) -> str:
    lines = [
        f"{result.input['path']}: {len(result.objects)} object(s), {result.n_grasped} with a grasp "
        f"({result.gripper['name']}, {result.gripper['n_fingers']} fingers)"
    ]
    for obj in result.objects:
        if obj.grasps:
            g = obj.grasps[0]
            thumb = ", ".join(f"{x:+.3f}" for x in g.contacts[0].position)
            lines.append(
                f"  object {obj.id}: {obj.n_points} points, {len(obj.grasps)} grasp(s), best score {g.score:.3f}, "
                f"width {g.width_m:.3f} m, thumb at ({thumb}) m"
            )
        else:
            lines.append(f"  object {obj.id}: {obj.n_points} points, no grasp: {obj.reason}")
    for warning in result.warnings:
        lines.append(f"  warning: {warning}")
    if result.timing_ms:
        lines.append(f"  total {result.timing_ms['total']:.0f} ms")
    return "\n".join(lines)


@main.command()
@click.argument("source", type=click.Path(path_type=Path))
@click.option("--color", type=click.Path(path_type=Path), help="Colour image registered with a depth image.")
@click.option("--intrinsics", type=click.Path(path_type=Path), help="Camera intrinsics (JSON, Open3D JSON or ROS camera_info YAML).")
@click.option("--depth-unit", type=float, help="Metres per raw depth unit (overrides the intrinsics file; default 0.001).")
@click.option("-g", "--gripper", default="paper-3f", show_default=True, help="Shipped gripper name or a YAML file.")
@click.option("-o", "--output", type=click.Path(path_type=Path), help="Write the JSON here (default: stdout).")
@click.option("--seed", type=click.IntRange(min=0), default=0, show_default=True, help="Seed of the RANSAC plane fit.")
@click.option("-k", "--top-k", type=click.IntRange(1, 100), default=5, show_default=True, help="Grasps per object.")
@click.option("--weights", help="Ranking weights, e.g. antipodality=1.5,curvature=1 (others keep the gripper's).")
@click.option("--box", help="Band-pass box xmin,xmax,ymin,ymax,zmin,zmax in metres (default -0.5,0.5,-0.5,0.5,0,1.5).")
@click.option("--viz", type=click.Path(path_type=Path), help="Write a PNG picture of the result.")
@click.option("--viz-stages", type=click.Path(path_type=Path), help="Write the paper's stage figures into this folder.")
@click.option("--sort-by", type=click.Choice(["score", "closure", "epsilon"]), default="score", show_default=True,  # params.SORT_ORDERS (not imported: --help stays fast)
              help="Order grasps by the ranking score; by planned force closure first, then score; or by the analytic epsilon quality.")
@click.option("--pose-convention", type=click.Choice(["z-approach", "x-approach"]), default="z-approach", show_default=True, help="Hand frame: z along the approach (MoveIt) or x (GPD).")
@click.option("--keep-colliding", is_flag=True, help="Keep grasps whose fingertips hit the table or a neighbour, marked collision_free: false.")
@click.option("--contact-model", type=click.Choice(["soft", "point"]), default="soft", show_default=True, help="Contact model of the quality metrics.")
@click.option("--friction", type=click.FloatRange(min=0, min_open=True, max=5), help="Friction coefficient (default: the gripper's, else 0.5).")
@click.option("--no-split", is_flag=True, help="Plain Euclidean clusters: do not split touching or stacked objects (docs/algorithm.md, section 1).")
@click.option(
    "--keep-mixed-pixels",
    is_flag=True,
    help="Keep a depth image's mixed pixels (the veil between an edge and the background) in the clustering: "
    "neither a frame whose sensor makes them nor an object without a grasp is clustered without them.",
)
@click.option("--no-timing", is_flag=True, help="Write timing_ms as null, for byte-identical repeated runs.")
@click.pass_context
@_guarded
def detect(ctx, source, color, intrinsics, depth_unit, gripper, output, seed, top_k, weights, box, viz, viz_stages,
           sort_by, pose_convention, keep_colliding, contact_model, friction, no_split, keep_mixed_pixels, no_timing):
    """Find objects in SOURCE and rank grasps for each; JSON to -o or stdout.

    SOURCE is a .ply, .pcd, .xyz or .npy cloud, a depth image (.png/.tif, with --intrinsics),
    or a folder holding depth.png, intrinsics.json and color.png.
    """
    from .gripper import load_gripper
    from .io import load_scene
    from .output import dumps, write_atomic
    from .params import ClusterParams, DetectParams, FilterParams, VeilParams
    from .pipeline import detect as run_detect

    spec = load_gripper(gripper)
    params = DetectParams(
        top_k=top_k,
        sort_by=sort_by,
        pose_convention=pose_convention,
        keep_colliding=keep_colliding,
        contact_model=contact_model,
        friction=friction,
        cluster=ClusterParams(split=not no_split),
        veil=VeilParams(enabled=not keep_mixed_pixels),
    )
    if box:
        lo_hi = _parse_floats(box, 6, "--box")
        try:
            params = params.replace(filter=FilterParams(*lo_hi))
        except GeoGraspError as err:
            raise click.BadParameter(str(err)) from None
    if weights:
        values, weights_cls = _parse_weights(weights)
        base = (spec.weights or weights_cls()).to_dict()
        base.update(values)
        try:
            params = params.replace(weights=weights_cls(**base))
        except GeoGraspError as err:
            raise click.BadParameter(str(err)) from None
    _check_targets([source, color, intrinsics], output, viz, viz_stages)
    scene = load_scene(source, color=color, intrinsics=intrinsics, depth_unit_m=depth_unit)
    result = run_detect(scene, spec, seed=seed, params=params)
    text = dumps(result.to_dict(timing=not no_timing))
    viz_new = viz is not None and not viz.exists()
    stages_new = viz_stages is not None and not viz_stages.exists()
    stages_before = set(viz_stages.iterdir()) if viz_stages is not None and not stages_new else set()
    try:
        if viz is not None or viz_stages is not None:
            from . import viz as viz_module

            if viz is not None:
                viz_module.render_result(result, viz)
            if viz_stages is not None:
                viz_stages.mkdir(parents=True, exist_ok=True)
                viz_module.render_stages(result, viz_stages)
        if output is not None:
            write_atomic(output, text)
        else:
            click.echo(text, nl=False)
    except BaseException:  # no picture of a run whose result was not written
        try:
            if viz_new:
                viz.unlink(missing_ok=True)
            if viz_stages is not None and viz_stages.is_dir():
                for made in set(viz_stages.iterdir()) - stages_before:
                    made.unlink(missing_ok=True)
                if stages_new:
                    viz_stages.rmdir()
        except OSError:  # the error that stopped the run is the one to report
            pass
        raise
    if not ctx.find_root().obj.get("quiet"):
        click.echo(_summary(result), err=True)


def _writable_folder(path: Path) -> bool:
    """Whether a file can be created in ``path`` or, if it does not exist yet, in the nearest
    folder above it (a probe file, created and removed: permission bits do not tell for root,
    ACLs or network filesystems)."""
    import tempfile

    probe = path
    while not probe.exists() and probe != probe.parent:
        probe = probe.parent
    if not probe.is_dir():
        return False
    try:
        fd, name = tempfile.mkstemp(prefix=".geograspevo-probe.", dir=probe)
    except OSError:
        return False
    os.close(fd)
    os.unlink(name)
    return True


def _check_targets(inputs: list, output: Path | None, viz: Path | None, viz_stages: Path | None) -> None:
    """Refuse, before anything runs, output paths that cannot be written: a file in a folder
    that does not exist or cannot be written into, a folder where a file goes, one of the
    ``inputs`` (paths or None); ``viz_stages`` must be a folder that can be made or written."""
    from .errors import InputError
    from .output import stream_fd

    for target in (output, viz):
        if target is None or stream_fd(target) is not None:
            continue
        if not (target.parent if str(target.parent) else Path(".")).is_dir():
            raise InputError("output folder does not exist", source=str(target))
        if target.is_dir():
            raise InputError("output path is a directory", source=str(target))
        if target.exists() and not target.is_file():
            continue  # a device or a pipe (/dev/null): written into
        real = Path(os.path.realpath(target)) if target.is_symlink() else target
        if not _writable_folder(real.parent if str(real.parent) else Path(".")):
            raise InputError("cannot write here: permission denied", source=str(target))
        for given in inputs:
            if given is not None and target.is_file() and Path(given).is_file() and os.path.samefile(target, given):
                raise InputError("the output would overwrite an input", source=str(target), hint="write it to another file")
    if viz_stages is not None:
        if viz_stages.exists() and not viz_stages.is_dir():
            raise InputError("exists and is not a folder (--viz-stages writes a folder of pictures)", source=str(viz_stages))
        if not _writable_folder(viz_stages):
            raise InputError("cannot write here: permission denied", source=str(viz_stages))


@main.group(invoke_without_command=True)
@click.pass_context
def grippers(ctx):
    """List the shipped grippers (or show / validate one)."""
    if ctx.invoked_subcommand is None:
        from .gripper import list_grippers, load_gripper

        for name in list_grippers():
            spec = load_gripper(name)
            click.echo(
                f"{name:16s} {spec.n_fingers} fingers  tip {spec.tip_size_mm:g} mm  "
                f"opening {spec.max_opening_m:g} m  {spec.description}"
            )


@grippers.command("show")
@click.argument("name")
@_guarded
def grippers_show(name):
    """Print one gripper, resolved (defaults filled in), as YAML."""
    import yaml

    from .gripper import load_gripper
    from .params import RankingWeights

    spec = load_gripper(name)
    data = spec.to_dict()
    data.setdefault("weights", RankingWeights().to_dict())  # the defaults a run uses for it
    click.echo(yaml.safe_dump(data, sort_keys=False, allow_unicode=True), nl=False)


@grippers.command("validate")
@click.argument("paths", nargs=-1, required=True, type=click.Path(path_type=Path))
@_guarded
def grippers_validate(paths):
    """Check gripper YAML files; one line per file, exit code 2 if any is invalid."""
    from .gripper import load_gripper

    bad = 0
    for path in paths:
        try:
            spec = load_gripper(path)
            click.echo(f"{path}: ok ({spec.name}, {spec.n_fingers} fingers)")
        except GeoGraspError as err:
            click.echo(f"error: {err}", err=True)
            bad += 1
    if bad:
        sys.exit(2)


@main.command()
@click.argument("result_json", type=click.Path(path_type=Path))
@click.option("--input", "input_path", type=click.Path(path_type=Path), help="The input scene (default: the path in the JSON).")
@click.option("--color", type=click.Path(path_type=Path), help="Colour image for a depth input.")
@click.option("--intrinsics", type=click.Path(path_type=Path), help="Intrinsics for a depth input.")
@click.option("-o", "--output", type=click.Path(path_type=Path), help="PNG to write (default RESULT.png).")
@click.option("--interactive", is_flag=True, help="Open an interactive Open3D window (needs a display).")
@_guarded
def show(result_json, input_path, color, intrinsics, output, interactive):
    """Re-draw a picture from a saved result and its input."""
    from .errors import InputError
    from .io import load_scene

    if not result_json.is_file():
        raise InputError("no such file", source=str(result_json))
    _check_targets([], output, None, None)
    try:
        data = json.loads(result_json.read_text(encoding="utf-8"))
    except (ValueError, UnicodeDecodeError) as err:
        raise InputError(f"not a JSON result: {err}", source=str(result_json)) from None
    if not isinstance(data, dict) or "objects" not in data or "input" not in data:
        raise InputError("not a GeoGraspEvo result (no objects/input)", source=str(result_json))
    if not isinstance(data["objects"], list) or not isinstance(data["input"], dict) or not (input_path or data["input"].get("path")):
        raise InputError("not a GeoGraspEvo result (objects must be a list, input must name its path)", source=str(result_json))
    source = input_path or Path(data["input"]["path"])
    if input_path is None and not source.is_absolute() and not source.exists() and (result_json.parent / source).exists():
        source = result_json.parent / source  # a relative input, written from the JSON's folder
    if data["input"].get("kind") == "rgbd":  # the JSON names the depth image only: look beside it
        folder = Path(source).parent
        if intrinsics is None:
            found = sorted(folder.glob("*intrinsics*.json")) + sorted(folder.glob("*camera*.json")) + sorted(folder.glob("*camera_info*.yaml"))
            intrinsics = found[0] if found else None
        if color is None:
            stem = Path(source).name.replace("depth", "color")
            same = folder / stem if stem != Path(source).name else None
            found = ([same] if same is not None and same.is_file() else []) + sorted(folder.glob("*colo*.png")) + sorted(folder.glob("*rgb*.png"))
            color = found[0] if found else None
    if data["input"].get("kind") == "rgbd" and intrinsics is None:
        raise InputError("the result is of a depth image: pass --intrinsics (none found beside it)", source=str(source))
    scene = load_scene(source, color=color, intrinsics=intrinsics)
    from . import viz as viz_module

    if interactive:
        viz_module.open_interactive(data, scene)
        return
    target = output or result_json.with_suffix(".png")
    try:
        viz_module.render_saved(data, scene, target)
    except (KeyError, TypeError, ValueError, IndexError, AttributeError) as err:
        raise InputError(f"malformed result: {type(err).__name__}: {str(err).splitlines()[0] if str(err) else ''}", source=str(result_json)) from None
    click.echo(f"wrote {target}", err=True)


@main.command()
@click.option("--meshes", "meshes", type=click.Path(path_type=Path), help="Folder of object meshes (OBJ/PLY/STL, metres), or of one subfolder per object (YCB's layout), for synthetic scenes.")
@click.option("--osd", type=click.Path(path_type=Path), help="Folder of OSD-labelled PCD clouds for segmentation accuracy.")
@click.option("-g", "--gripper", "grippers", multiple=True, default=["paper-3f"], show_default=True, help="Gripper(s) to evaluate (repeat the option).")
@click.option("-n", "--scenes", type=click.IntRange(1, 100000), default=50, show_default=True, help="Synthetic scenes per gripper.")
@click.option("--seed", type=click.IntRange(min=0), default=0, show_default=True)
@click.option("--held-out", type=click.FloatRange(0, 0.95), default=0.3, show_default=True, help="Fraction of scenes (the last ones) held out from weight tuning.")
@click.option("--tune-weights", is_flag=True, help="Choose the ranking weights on the training scenes, then report with them.")
@click.option("--no-baselines", is_flag=True, help="Skip the random-antipodal and two-finger GeoGrasp baselines.")
@click.option("--lift", is_flag=True, help="Also lift each top-1 grasp in MuJoCo (pip install 'geograspevo[sim]').")
@click.option("-o", "--output", "out_dir", type=click.Path(path_type=Path), required=True, help="Folder for report.md, grasps.csv and the plots.")
@click.pass_context
@_guarded
def evaluate(ctx, meshes, osd, grippers, scenes, seed, held_out, tune_weights, no_baselines, lift, out_dir):
    """Measure grasps against ground truth: synthetic scenes from meshes, and/or OSD segmentation."""
    from . import evaluate as ev
    from .errors import InputError

    if meshes is None and osd is None:
        raise click.UsageError("give --meshes DIR and/or --osd DIR")
    for folder in (meshes, osd):
        if folder is not None and not folder.exists():
            raise InputError("no such folder", source=str(folder))
    for existing in (out_dir, *out_dir.parents):  # fail before the work, not after it
        if existing.exists():
            if not existing.is_dir():
                raise InputError("exists and is not a folder", source=str(existing))
            if not _writable_folder(existing):
                raise InputError("cannot write here: permission denied", source=str(out_dir))
            break
    quiet = ctx.find_root().obj.get("quiet")
    params = ev.EvalParams(n_scenes=scenes, seed=seed, held_out_fraction=held_out, baselines=not no_baselines, lift=lift)
    rows, segmentation, header = [], [], []
    weights = None
    if meshes is not None:
        if tune_weights:
            weights, table = ev.tune_weights(meshes, grippers, params, progress=None if quiet else ev._stderr_progress("tuning"))
            header.append("Weights chosen on the training scenes: " + json.dumps(weights.to_dict()))
            header.append("")
            header.append("| weights | FC executed | grasp found (fits) | min mu (median) |")
            header.append("|---|---|---|---|")
            for t in table:
                header.append(f"| {json.dumps(t['weights'])} | {ev._fmt(t['fc_executed'], True)} | {ev._fmt(t['grasp_found_fitting'], True)} | {ev._fmt(t['mu_min_executed'])} |")
        rows = ev.evaluate_scenes(meshes, grippers, params, weights=weights, progress=None if quiet else ev._stderr_progress("scenes"))
        header.insert(0, f"Meshes: `{meshes}`; grippers: {', '.join(grippers)}; {scenes} scenes, seed {seed}, "
                      f"last {held_out:.0%} held out; friction {params.friction}.")
    if osd is not None:
        segmentation = ev.evaluate_segmentation(osd, grippers[0], seed)
        if not segmentation:
            log.warning("%s: no cloud has per-point labels: no segmentation figures", osd)
            header.append(f"No cloud in `{osd}` has per-point (OSD) labels: no segmentation figures.")
    report = ev.write_report(rows, out_dir, segmentation, "\n".join(header))
    click.echo(f"wrote {report}", err=True)


from .batch import batch_command  # noqa: E402 - registered last; batch.py imports only click and stdlib at the top

main.add_command(batch_command)


if __name__ == "__main__":  # pragma: no cover
    main()
