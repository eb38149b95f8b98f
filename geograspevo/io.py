"""Reading scenes: point clouds (PLY, PCD, XYZ, NPY) and depth images with intrinsics.

Everything is returned in the camera optical frame (x right, y down, z forward), metres.
"""

from __future__ import annotations

import itertools
import json
import logging
import numbers
import re
import stat
import struct
import warnings
import zlib
import dataclasses
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from ._o3d import o3d
from .errors import ConfigError, GeometryError, InputError
from .gripper import strict_yaml

__all__ = ["Intrinsics", "Scene", "load_scene", "scene_from_depth", "load_intrinsics", "read_image", "depth_to_points", "check_points"]

log = logging.getLogger(__name__)

CLOUD_SUFFIXES = {".ply", ".pcd", ".xyz", ".xyzn", ".xyzrgb", ".pts", ".txt", ".npy"}
IMAGE_SUFFIXES = {".png", ".tif", ".tiff"}
MAX_PLAUSIBLE_M = 50.0  # a coordinate beyond this (in metres) means the file is not in metres
MIN_PLAUSIBLE_DEPTH_M = 0.02  # a median depth below this (in metres) means a wrong depth unit

FOCAL_PER_SIDE = (0.035, 100.0)  # plausible focal lengths, px per px of the image's longer side (fields of view of about 0.6 to 172 degrees)
MAX_IMAGE_PIXELS = 1 << 28  # a depth image larger than this (16k x 16k) is refused, not decoded
HEADER_MAX_LINES = 1_000_000  # PLY and PCD headers: comment lines included


@dataclass(frozen=True)
class Intrinsics:
    """Pinhole camera intrinsics; pixel (u, v) sees direction ((u - cx) / fx, (v - cy) / fy, 1)."""

    width: int
    height: int
    fx: float
    fy: float
    cx: float
    cy: float
    depth_unit_m: float | None = None  # metres per raw depth unit, if the file says
    size_assumed: bool = field(default=False, compare=False)  # no size in the file: (2 cx + 1) x (2 cy + 1), replaced by a depth image's own

    def __post_init__(self) -> None:
        for key in ("width", "height"):
            value = getattr(self, key)
            if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, np.integer)):
                raise ConfigError(f"{key}: expected a whole number of pixels, got {value!r}")
        for key in ("fx", "fy", "cx", "cy"):
            value = getattr(self, key)
            if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, float, np.integer, np.floating)):
                raise ConfigError(f"{key}: expected a number, got {value!r}")
        for key in ("fx", "fy"):
            value = getattr(self, key)
            if not np.isfinite(value) or value <= 0:
                raise ConfigError(f"{key}: focal length must be positive, got {value}")
        for key in ("cx", "cy"):
            if not np.isfinite(getattr(self, key)):
                raise ConfigError(f"{key}: principal point must be finite")
        if self.width <= 0 or self.height <= 0:
            raise ConfigError(f"image size must be positive, got {self.width}x{self.height}")
        side = max(self.width, self.height)
        for key in ("fx", "fy"):  # a field of view between about 0.6 and 172 degrees
            value = getattr(self, key)
            if not FOCAL_PER_SIDE[0] * side <= value <= FOCAL_PER_SIDE[1] * side:
                raise ConfigError(
                    f"{key}: focal length {value:g} px is implausible for a {self.width}x{self.height} image "
                    f"(expected {FOCAL_PER_SIDE[0] * side:g} to {FOCAL_PER_SIDE[1] * side:g} px)"
                )
        if self.depth_unit_m is not None and not (np.isfinite(self.depth_unit_m) and self.depth_unit_m > 0):
            raise ConfigError(f"depth_unit_m must be positive, got {self.depth_unit_m}")

    def project(self, points: np.ndarray) -> np.ndarray:
        """(N, 3) camera-frame points to (N, 2) pixel coordinates (u, v); z <= 0 gives NaN."""
        points = np.asarray(points, dtype=np.float64).reshape(-1, 3)
        z = points[:, 2]
        with np.errstate(divide="ignore", invalid="ignore"):
            u = np.where(z > 0, self.fx * points[:, 0] / z + self.cx, np.nan)
            v = np.where(z > 0, self.fy * points[:, 1] / z + self.cy, np.nan)
        return np.stack([u, v], axis=1)

    def to_dict(self) -> dict[str, Any]:
        return {"width": self.width, "height": self.height, "fx": self.fx, "fy": self.fy, "cx": self.cx, "cy": self.cy}


@dataclass(frozen=True, eq=False)
class Scene:
    """One view of a scene.

    Attributes
    ----------
    points : (N, 3) float64
        Finite points, camera optical frame, metres.
    colors : (N, 3) uint8 or None
    pixels : (N,) int64 or None
        Flat pixel index ``v * width + u`` of each point, for organised clouds and depth images.
    intrinsics : Intrinsics or None
        Given, or estimated from an organised cloud.
    image : (H, W, 3) uint8 or None
        The colour image, for depth input or organised coloured clouds.
    labels : (N,) int64 or None
        Per-point labels found in the file (e.g. OSD's ``label`` field).
    path, kind : str
        Where it came from, and ``"ply"``, ``"pcd"``, ``"xyz"``, ``"npy"``, ``"rgbd"`` or ``"array"``.
    n_raw : int
        Points or pixels in the input, invalid ones included.
    """

    points: np.ndarray
    colors: np.ndarray | None = None
    pixels: np.ndarray | None = None
    intrinsics: Intrinsics | None = None
    image: np.ndarray | None = None
    labels: np.ndarray | None = None
    path: str = "<array>"
    kind: str = "array"
    n_raw: int = 0

    @property
    def n_points(self) -> int:
        return int(self.points.shape[0])


def check_points(points: Any, source: str = "<array>") -> np.ndarray:
    """Coerce to a (N, 3) float64 array of finite points; NaN/inf rows are dropped.

    Raises
    ------
    InputError
        Wrong shape or not numeric.
    """
    if np.iscomplexobj(points):
        raise InputError("expected real (N, 3) points, got complex numbers", source=source)
    try:
        arr = np.asarray(points, dtype=np.float64)
    except (TypeError, ValueError):
        raise InputError("expected numeric (N, 3) points", source=source) from None
    if arr.ndim == 3 and arr.shape[2] >= 3:  # organised (H, W, 3)
        arr = arr[:, :, :3].reshape(-1, 3)
    if arr.ndim != 2 or arr.shape[1] != 3:
        raise InputError(f"expected points with shape (N, 3), got {arr.shape}", source=source)
    return arr


def _finite_rows(points: np.ndarray) -> np.ndarray:
    return np.isfinite(points).all(axis=1)


def _check_scale(points: np.ndarray, source: str, from_depth: bool = False) -> None:
    """Refuse a cloud of which more than 5 % of the points lie more than ``MAX_PLAUSIBLE_M`` from
    the origin along some axis (a few stray far points in a metre cloud are the band-pass
    filter's to drop). Points at the origin (an organised cloud's invalid pixels) do not count."""
    reach = np.abs(points).max(axis=1) if points.size else np.zeros(0)
    reach = reach[np.isfinite(reach) & (reach > 0)]
    if not reach.size:
        return
    typical = float(np.percentile(reach, 95))
    if typical > MAX_PLAUSIBLE_M:
        hint = (
            "check the depth unit (--depth-unit, the intrinsics' depth_unit_m; float depth is in metres) and the focal lengths"
            if from_depth else "the file is probably in millimetres: convert it to metres (divide by 1000)"
        )
        raise GeometryError(f"coordinates up to {typical:.3g} (95 % of the points) are implausible in metres", source=source, hint=hint)


def _estimate_intrinsics(points: np.ndarray, pixels: np.ndarray, width: int, height: int) -> Intrinsics | None:
    """Fit fx, cx, fy, cy of an organised cloud from u = fx x / z + cx (least squares)."""
    z = points[:, 2]
    ok = z > 1e-6
    if ok.sum() < 100:
        return None
    u = (pixels[ok] % width).astype(np.float64)
    v = (pixels[ok] // width).astype(np.float64)
    xz = points[ok, 0] / z[ok]
    yz = points[ok, 1] / z[ok]
    try:
        (fx, cx), *_ = np.linalg.lstsq(np.stack([xz, np.ones_like(xz)], 1), u, rcond=None)
        (fy, cy), *_ = np.linalg.lstsq(np.stack([yz, np.ones_like(yz)], 1), v, rcond=None)
        return Intrinsics(width, height, float(fx), float(fy), float(cx), float(cy))
    except (np.linalg.LinAlgError, ConfigError):
        return None


# --------------------------------------------------------------------------- point clouds


def _pcd_header(path: Path) -> tuple[dict[str, list[str]], int]:
    """The header's fields (upper-case keys) and the byte offset where the data start."""
    header: dict[str, list[str]] = {}
    offset = 0
    with open(path, "rb") as fh:
        for _ in range(HEADER_MAX_LINES):  # a header may carry many comment lines
            line = fh.readline()
            if not line:
                break
            offset += len(line)
            text = line.decode("ascii", errors="replace").strip()
            if not text or text.startswith("#"):
                continue
            key, *values = text.split()
            header[key.upper()] = values
            if key.upper() == "DATA":
                break
    return header, offset


_PCD_DATA = ("ascii", "binary", "binary_compressed")


def _pcd_layout(header: dict[str, list[str]], source: str) -> tuple[list[str], list[str], list[int], list[int], int, int, int]:
    """Fields, types, sizes, counts, width, height and point count of a PCD header, checked."""
    fields = [f.lower() for f in header["FIELDS"]]
    if not {"x", "y", "z"} <= set(fields):
        raise InputError(f"PCD has no x y z fields (fields: {' '.join(fields)})", source=source)
    n = len(fields)
    types = [t.upper() for t in header.get("TYPE", ["F"] * n)]
    try:
        sizes = [int(v) for v in header.get("SIZE", ["4"] * n)]
        counts = [int(v) for v in header.get("COUNT", ["1"] * n)]
        height = int(header.get("HEIGHT", ["1"])[0])
        width = int(header["WIDTH"][0]) if "WIDTH" in header else None
        n_declared = int(header["POINTS"][0]) if "POINTS" in header else None
    except (ValueError, IndexError):
        raise InputError("PCD header has a non-integer SIZE/COUNT/WIDTH/HEIGHT/POINTS", source=source) from None
    if width is None and n_declared is None:
        raise InputError("PCD header has neither WIDTH nor POINTS", source=source)
    if not (len(types) == len(sizes) == len(counts) == n):
        raise InputError(f"PCD header lists {n} FIELDS but {len(types)} TYPE, {len(sizes)} SIZE, {len(counts)} COUNT", source=source)
    if min(sizes + counts) <= 0 or height <= 0 or min(v for v in (width, n_declared, 0) if v is not None) < 0:
        raise InputError("PCD header has a non-positive SIZE, COUNT, HEIGHT or a negative WIDTH/POINTS", source=source)
    width = width if width is not None else n_declared // height
    n_declared = n_declared if n_declared is not None else width * height
    if width * height != n_declared:
        raise InputError(f"PCD header says WIDTH x HEIGHT = {width}x{height} but POINTS {n_declared}", source=source)
    for name, kind, size in zip(fields, types, sizes):
        if kind not in ("F", "U", "I") or size not in ((4, 8) if kind == "F" else (1, 2, 4, 8)):
            raise InputError(f"PCD field {name} has TYPE {kind} SIZE {size}: not a PCD type", source=source)
    mode = header["DATA"][0].lower() if header["DATA"] else ""
    if mode not in _PCD_DATA:
        raise InputError(f"unsupported PCD DATA {mode!r} (expected ascii, binary or binary_compressed)", source=source)
    for axis in "xyz":
        i = fields.index(axis)
        if types[i] != "F" or sizes[i] not in (4, 8) or counts[i] != 1:
            raise InputError(f"PCD field {axis} is TYPE {types[i]} SIZE {sizes[i]} COUNT {counts[i]}: expected one float (F 4 or F 8)", source=source)
    return fields, types, sizes, counts, width, height, n_declared


def _read_pcd_ascii(path: Path, offset: int, fields, types, sizes, counts, n_declared: int):
    """x y z (rounded to their declared float size, as a binary file would hold them), colours
    and labels of an ASCII PCD, read strictly: every row numeric, with one value per field
    component, and as many rows as POINTS."""
    source = str(path)
    with open(path, "rb") as fh:
        fh.seek(offset)
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")  # an empty body: counted below
                data = np.loadtxt(fh, dtype=np.float64, ndmin=2)
        except ValueError as err:
            raise InputError(f"malformed PCD data: {_numpy_message(err)}", source=source) from None
    n_cols = sum(counts)
    if data.shape[0] < n_declared:
        raise InputError(f"PCD header says {n_declared} points, the data has {data.shape[0]} rows", source=source)
    if data.shape[0] > n_declared:  # PCL and Open3D stop at POINTS
        log.warning("%s: the data has %d rows, the header's POINTS %d: the rest is ignored", source, data.shape[0], n_declared)
        data = data[:n_declared]
    if n_declared and data.shape[1] < n_cols:
        raise InputError(f"PCD rows have {data.shape[1]} values, the header's fields {n_cols}", source=source)
    if n_declared and data.shape[1] > n_cols:  # Open3D reads the first ones
        log.warning("%s: rows have %d values, the header's fields %d: the rest is ignored", source, data.shape[1], n_cols)
    start = np.cumsum([0] + counts[:-1])
    column = {name: int(c) for name, c in zip(fields, start)}

    def as_float(name):
        values = data[:, column[name]] if n_declared else np.zeros(0)
        return values.astype(np.float32).astype(np.float64) if sizes[fields.index(name)] == 4 else values

    points = np.stack([as_float(a) for a in "xyz"], axis=1).reshape(-1, 3)
    colors = labels = None
    for name in ("rgb", "rgba"):
        if name in column and n_declared:
            i = fields.index(name)
            raw = data[:, column[name]]
            finite = raw[np.isfinite(raw)]
            pcl_int = finite.size > 0 and bool(np.all((finite == np.round(finite)) & (finite >= 0) & (finite < 2**32))) and finite.max() >= 256
            if types[i] == "F" and not pcl_int:
                packed = raw.astype(np.float32).view(np.uint32)
            else:
                packed = np.where(np.isfinite(raw), raw, 0).astype(np.int64).astype(np.uint32)
            colors = np.stack([(packed >> 16) & 255, (packed >> 8) & 255, packed & 255], axis=1).astype(np.uint8)
            break
    if "label" in column and n_declared:
        labels = np.nan_to_num(data[:, column["label"]]).astype(np.int64)
    return points, colors, labels


def _numpy_message(err: Exception) -> str:
    """numpy's parse error without its advice to the programmer (``; use `usecols` ...``)."""
    text = str(err).splitlines()[0] if str(err) else type(err).__name__
    return text.split(";")[0].strip()


def _o3d_message(err: Exception) -> str:
    """An Open3D error's message without its colour codes and C++ source location."""
    text = re.sub(r"\x1b\[[0-9;]*m", "", str(err)).strip().splitlines()[0] if str(err).strip() else type(err).__name__
    text = re.sub(r"^\[Open3D Error\]\s*(\([^)]*\)\s*)?", "", text).strip()
    return re.sub(r"^\)?\s*\S*/cpp/open3d/\S+:\d+:\s*", "", text)[:200]  # a C++ source location


def _read_pcd(path: Path) -> tuple[np.ndarray, np.ndarray | None, np.ndarray | None, tuple[int, int] | None]:
    header, offset = _pcd_header(path)
    if "FIELDS" not in header or "DATA" not in header:
        raise InputError("not a PCD file (no FIELDS/DATA header)", source=str(path))
    fields, types, sizes, counts, width, height, n_declared = _pcd_layout(header, str(path))
    mode = header["DATA"][0].lower()
    if mode == "ascii":
        points, colors, labels = _read_pcd_ascii(path, offset, fields, types, sizes, counts, n_declared)
    else:
        need = n_declared * sum(sz * c for sz, c in zip(sizes, counts))
        have = path.stat().st_size - offset
        if mode == "binary":
            if have < need:
                raise InputError(f"truncated PCD: header says {n_declared} points ({need} bytes), the file holds {have} data bytes", source=str(path))
        else:  # binary_compressed: the compressed and the uncompressed size, then the LZF data
            with open(path, "rb") as fh:
                fh.seek(offset)
                sizes_raw = fh.read(8)
            if len(sizes_raw) < 8:
                raise InputError("truncated PCD: no compressed data", source=str(path))
            packed, unpacked = struct.unpack("<II", sizes_raw)
            if unpacked != need:
                raise InputError(f"corrupt PCD: header says {n_declared} points ({need} bytes), the compressed data holds {unpacked}", source=str(path))
            if packed > have - 8:
                raise InputError(f"truncated PCD: {have - 8} compressed bytes, the data says {packed}", source=str(path))
        try:
            cloud = o3d().t.io.read_point_cloud(str(path), remove_nan_points=False, remove_infinite_points=False)
        except RuntimeError as err:
            raise InputError(f"unreadable PCD: {_o3d_message(err)}", source=str(path)) from None
        attrs = set(cloud.point)
        if "positions" not in attrs:
            raise InputError("unreadable or truncated PCD (no points decoded)", source=str(path))
        points = cloud.point["positions"].numpy().astype(np.float64)
        if points.shape[0] != n_declared:
            raise InputError(f"truncated PCD: header says {n_declared} points, read {points.shape[0]}", source=str(path))
        colors = cloud.point["colors"].numpy() if "colors" in attrs else None
        if colors is not None and colors.dtype != np.uint8:
            colors = np.clip(np.asarray(colors, dtype=np.float64) * (255.0 if colors.max() <= 1.0 else 1.0), 0, 255)
            colors = colors.astype(np.uint8)
        labels = cloud.point["label"].numpy().reshape(-1).astype(np.int64) if "label" in attrs else None
    organised = (width, height) if height > 1 and width * height == points.shape[0] else None
    return points, colors, labels, organised


_PLY_SIZES = {"char": 1, "uchar": 1, "int8": 1, "uint8": 1, "short": 2, "ushort": 2, "int16": 2, "uint16": 2,
              "int": 4, "uint": 4, "int32": 4, "uint32": 4, "float": 4, "float32": 4, "double": 8, "float64": 8}


def _check_ply(path: Path) -> tuple[str, list, int]:
    """Refuse a PLY whose header is missing or malformed, that has no x y z vertex properties,
    or whose data is shorter than the header says (Open3D would return garbage for a truncated
    file). Returns the format, the elements ``[name, count, [(type, property), ...], has_list]``
    and the byte offset where the data start."""
    source = str(path)
    with open(path, "rb") as fh:
        if fh.readline().strip() != b"ply":
            raise InputError("not a PLY file (no 'ply' magic)", source=source)
        fmt, elements, current = None, [], None
        for _ in range(HEADER_MAX_LINES):
            line = fh.readline()
            if not line:
                raise InputError("truncated PLY header (no end_header)", source=source)
            words = line.decode("ascii", errors="replace").split()
            if not words:
                continue
            if words[0] == "format" and len(words) > 1:
                fmt = words[1]
            elif words[0] == "element":
                try:
                    if len(words) != 3:
                        raise ValueError
                    current = [words[1], int(words[2]), [], False]
                except ValueError:
                    raise InputError(f"bad PLY element line: {line.strip()!r}", source=source) from None
                if current[1] < 0:
                    raise InputError(f"PLY element {words[1]} has a negative count {current[1]}", source=source)
                elements.append(current)
            elif words[0] == "property":
                if current is None:
                    raise InputError("PLY property before any element", source=source)
                if len(words) >= 5 and words[1] == "list":
                    if words[2] not in _PLY_SIZES or words[3] not in _PLY_SIZES:
                        raise InputError(f"bad PLY property line: {line.strip()!r}", source=source)
                    current[3] = True
                    current[2].append(("list", words[4]))
                    current.append(_PLY_SIZES[words[2]])  # the list's count field: at least this per element
                elif len(words) == 3 and words[1] in _PLY_SIZES:
                    current[2].append((words[1], words[2]))
                else:
                    raise InputError(f"bad PLY property line: {line.strip()!r}", source=source)
            elif words[0] == "end_header":
                break
        data_start = fh.tell()
        vertex = next((e for e in elements if e[0] == "vertex"), None)
        if vertex is None or not {"x", "y", "z"} <= {name for _, name in vertex[2]}:
            raise InputError("PLY has no vertex element with x y z properties", source=source)
        if fmt == "ascii":
            lines = sum(1 for line in fh if line.strip())
            if lines < vertex[1]:
                raise InputError(f"truncated PLY: header says {vertex[1]} vertices, file has {lines} data lines", source=source)
        elif fmt in ("binary_little_endian", "binary_big_endian"):
            need = 0
            for name, count, props, has_list, *list_counts in elements:
                # a list's items are not known from the header: its count field at least
                need += count * (sum(_PLY_SIZES[t] for t, _ in props if t != "list") + sum(list_counts))
            have = path.stat().st_size - data_start
            if have < need:
                raise InputError(f"truncated PLY: {have} data bytes, the header needs at least {need}", source=source)
        else:
            raise InputError(f"unknown PLY format {fmt!r}", source=source)
    return fmt, elements, data_start


def _read_ply_ascii(path: Path, elements: list, data_start: int) -> tuple[np.ndarray, np.ndarray | None] | None:
    """x y z (rounded to their declared float size) and colours of an ASCII PLY's vertices, read
    strictly (``inf`` and ``nan`` are values, dropped later like a PCD's invalid points); None
    when the vertex element has list properties or follows a list element (left to Open3D)."""
    skip = 0
    for name, count, props, has_list, *_ in elements:
        if name == "vertex":
            break
        if has_list:
            return None
        skip += count
    _, n_vertex, props, has_list, *_ = next(e for e in elements if e[0] == "vertex")
    if has_list:
        return None
    names = [name for _, name in props]
    with open(path, "rb") as fh:
        fh.seek(data_start)
        rows = (line for line in fh if line.strip())  # one element per non-blank line
        rows = itertools.islice(rows, skip, skip + n_vertex)
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                data = np.loadtxt(rows, dtype=np.float64, ndmin=2)
        except ValueError as err:
            raise InputError(f"malformed PLY vertex data: {_numpy_message(err)}", source=str(path)) from None
    if data.shape[0] != n_vertex or (n_vertex and data.shape[1] != len(props)):
        raise InputError(f"PLY vertex rows: expected {n_vertex} of {len(props)} values, got {data.shape[0]} of {data.shape[1]}", source=str(path))
    if n_vertex == 0:
        return np.zeros((0, 3)), None

    def column(name):
        kind = props[names.index(name)][0]
        values = data[:, names.index(name)]
        return values.astype(np.float32).astype(np.float64) if kind in ("float", "float32") else values

    points = np.stack([column(a) for a in "xyz"], axis=1)
    colors = None
    if {"red", "green", "blue"} <= set(names):
        rgb = np.stack([data[:, names.index(c)] for c in ("red", "green", "blue")], axis=1)
        kind = props[names.index("red")][0]
        if kind in ("float", "float32", "double", "float64"):
            rgb = rgb * 255.0
        elif kind in ("ushort", "uint16"):
            rgb = rgb / 257.0
        colors = np.clip(np.rint(np.nan_to_num(rgb)), 0, 255).astype(np.uint8)
    return points, colors


def _read_ply(path: Path) -> tuple[np.ndarray, np.ndarray | None]:
    fmt, elements, data_start = _check_ply(path)
    if fmt == "ascii":
        parsed = _read_ply_ascii(path, elements, data_start)
        if parsed is not None:
            return parsed
    try:
        cloud = o3d().t.io.read_point_cloud(str(path), remove_nan_points=False, remove_infinite_points=False)
    except RuntimeError as err:
        raise InputError(f"unreadable PLY: {_o3d_message(err)}", source=str(path)) from None
    if "positions" not in set(cloud.point):
        raise InputError("unreadable or truncated PLY (no vertices decoded)", source=str(path))
    points = cloud.point["positions"].numpy().astype(np.float64)
    colors = None
    if "colors" in set(cloud.point):
        c = cloud.point["colors"].numpy()
        colors = c if c.dtype == np.uint8 else np.clip(np.rint(np.asarray(c, np.float64) * 255.0), 0, 255).astype(np.uint8)
    return points, colors


def _read_text_cloud(path: Path) -> np.ndarray:
    try:
        data = np.loadtxt(path, dtype=np.float64, ndmin=2, comments=("#", "//"))
    except (ValueError, UnicodeDecodeError) as err:
        raise InputError(f"not a text point cloud: {str(err).splitlines()[0]}", source=str(path)) from None
    if data.size == 0:
        return np.zeros((0, 3))
    if data.shape[1] < 3:
        raise InputError(f"expected at least 3 columns (x y z), got {data.shape[1]}", source=str(path))
    return data[:, :3]


def _load_npy(path: Path) -> np.ndarray:
    """An .npy array (no pickled objects), or an InputError naming the file."""
    with open(path, "rb") as fh:
        if fh.read(6) != b"\x93NUMPY":
            raise InputError("not an .npy file (no NUMPY magic)", source=str(path))
    try:
        return np.load(path, allow_pickle=False)
    except (ValueError, OSError, EOFError) as err:
        problem = "holds Python objects, not numbers" if "pickle" in str(err) else _numpy_message(err)
        raise InputError(f"not a readable .npy array: {problem}", source=str(path)) from None


def _read_npy(path: Path) -> np.ndarray:
    return check_points(_load_npy(path), source=str(path))


# --------------------------------------------------------------------------- images


def _packbits_decode(data: bytes, expected: int) -> bytes:
    out = bytearray()
    i, n = 0, len(data)
    while i < n and len(out) < expected:
        h = data[i]
        i += 1
        if h < 128:
            out += data[i : i + h + 1]
            i += h + 1
        elif h > 128:
            out += bytes([data[i]]) * (257 - h)
            i += 1
    return bytes(out)


def _read_tiff(path: Path) -> np.ndarray:
    """Baseline TIFF (uncompressed, PackBits or Deflate strips; 8/16-bit int or 32-bit float)."""
    raw = path.read_bytes()
    if raw[:4] not in (b"II*\x00", b"MM\x00*"):
        raise InputError("not a TIFF file", source=str(path))
    bo = "<" if raw[:2] == b"II" else ">"
    try:
        (ifd,) = struct.unpack(bo + "I", raw[4:8])
        (count,) = struct.unpack(bo + "H", raw[ifd : ifd + 2])
        tags: dict[int, list[int]] = {}
        sizes = {1: 1, 3: 2, 4: 4, 16: 8}
        codes = {1: "B", 3: "H", 4: "I", 16: "Q"}
        for k in range(count):
            tag, typ, n, value = struct.unpack(bo + "HHI4s", raw[ifd + 2 + 12 * k : ifd + 14 + 12 * k])
            if typ not in sizes:
                continue
            nbytes = sizes[typ] * n
            if nbytes > len(raw):  # a count no file this size holds: do not build it
                raise InputError(f"corrupt TIFF header: tag {tag} claims {n} values", source=str(path))
            blob = value[:nbytes] if nbytes <= 4 else raw[struct.unpack(bo + "I", value)[0] :][:nbytes]
            tags[tag] = list(struct.unpack(bo + codes[typ] * n, blob))
        width, height = tags[256][0], tags[257][0]
        bits = tags.get(258, [1])[0]
        compression = tags.get(259, [1])[0]
        spp = tags.get(277, [1])[0]
        fmt = tags.get(339, [1])[0]
        offsets, counts = tags[273], tags[279]
    except (KeyError, struct.error, IndexError):
        raise InputError("corrupt or unsupported TIFF header", source=str(path)) from None
    dtypes = {(8, 1): "u1", (16, 1): "u2", (16, 2): "i2", (32, 1): "u4", (32, 3): "f4", (64, 3): "f8"}
    if (bits, fmt) not in dtypes or compression not in (1, 8, 32946, 32773):
        raise InputError(f"unsupported TIFF ({bits}-bit, format {fmt}, compression {compression})", source=str(path))
    dtype = np.dtype(bo + dtypes[(bits, fmt)])
    expected = width * height * spp * dtype.itemsize
    if width * height > MAX_IMAGE_PIXELS or not 1 <= spp <= 4:
        raise InputError(f"implausible TIFF size: {width}x{height} pixels, {spp} samples each", source=str(path))
    chunks, have = [], 0
    for off, cnt in zip(offsets, counts):
        if have >= expected:  # the image is full: strips beyond it (or repeated ones) are not decoded
            break
        strip = raw[off : off + cnt]
        if compression == 32773:
            strip = _packbits_decode(strip, expected - have)
        elif compression in (8, 32946):
            try:
                strip = zlib.decompressobj().decompress(strip, expected - have)  # no more than the image still needs
            except zlib.error:
                raise InputError("corrupt Deflate data in TIFF", source=str(path)) from None
        chunks.append(strip)
        have += len(strip)
    data = b"".join(chunks)
    if len(data) < expected:
        raise InputError(f"truncated TIFF: {len(data)} of {expected} bytes", source=str(path))
    arr = np.frombuffer(data[:expected], dtype=dtype).reshape(height, width, spp)
    return arr[:, :, 0] if spp == 1 else arr


def _ends_with(path: Path, marker: bytes, window: int = 65536) -> bool:
    """Whether an image file's end-of-image marker lies in its last ``window`` bytes (data
    after it, which decoders ignore, is allowed; a truncated file has none)."""
    with open(path, "rb") as fh:
        fh.seek(max(0, path.stat().st_size - window))
        return marker in fh.read()


def read_image(path: str | Path) -> np.ndarray:
    """Read a PNG, TIFF or NPY image into a numpy array (H, W) or (H, W, C).

    Raises
    ------
    InputError
        Missing, unreadable or not an image.
    """
    path = Path(path)
    _check_file(path)
    suffix = path.suffix.lower()
    if suffix in (".tif", ".tiff"):
        return _read_tiff(path)
    if suffix == ".npy":
        return _load_npy(path)
    if suffix not in (".png", ".jpg", ".jpeg"):
        raise InputError(f"unsupported image type {suffix!r}", source=str(path), hint="use PNG, TIFF or NPY")
    with open(path, "rb") as fh:
        magic = fh.read(8)
    if suffix == ".png" and magic != b"\x89PNG\r\n\x1a\n":
        raise InputError("not a PNG file", source=str(path))
    if suffix in (".jpg", ".jpeg"):  # libjpeg would print its own complaint before ours
        if magic[:2] != b"\xff\xd8":
            raise InputError("not a JPEG file", source=str(path))
        if not _ends_with(path, b"\xff\xd9"):
            raise InputError("truncated JPEG (no end-of-image marker)", source=str(path))
    if suffix == ".png" and not _ends_with(path, b"IEND"):  # Open3D decodes a truncated PNG's first rows silently
        raise InputError("truncated PNG (no IEND chunk at its end)", source=str(path))
    image = o3d().io.read_image(str(path))
    arr = np.asarray(image)
    if arr.ndim < 2 or arr.size == 0:
        raise InputError("unreadable or truncated image", source=str(path))
    return arr.copy()


# --------------------------------------------------------------------------- intrinsics


def _intrinsics_from_mapping(data: Any, source: str) -> Intrinsics:
    if not isinstance(data, dict):
        raise ConfigError("expected a mapping of camera intrinsics", source=source)
    width = data.get("width", data.get("image_width", data.get("img_width")))
    height = data.get("height", data.get("image_height", data.get("img_height")))
    unit = data.get("depth_unit_m", data.get("depth_scale_m"))
    scalars = ("fx", "fy", "cx", "cy", "x_offset", "y_offset", "ppx", "ppy", "width", "height",
               "image_width", "image_height", "img_width", "img_height", "depth_unit_m", "depth_scale_m")
    for key in scalars:
        value = data.get(key)
        if value is not None and (isinstance(value, (bool, np.bool_)) or not isinstance(value, numbers.Real)):
            raise ConfigError(f"{key}: expected a number, got {value!r}", source=source)
    if "intrinsic_matrix" in data:  # Open3D PinholeCameraIntrinsic: column-major 3x3
        k = np.asarray(data["intrinsic_matrix"], dtype=np.float64).reshape(3, 3).T
    elif "camera_matrix" in data:  # ROS camera_info YAML (camera_calibration_parsers)
        cm = data["camera_matrix"]
        k = np.asarray(cm["data"] if isinstance(cm, dict) else cm, dtype=np.float64).reshape(3, 3)
    elif "K" in data or "k" in data:
        k = np.asarray(data.get("K", data.get("k")), dtype=np.float64).reshape(3, 3)
    elif {"fx", "fy"} <= set(data):
        cx = data.get("cx", data.get("x_offset", data.get("ppx")))
        cy = data.get("cy", data.get("y_offset", data.get("ppy")))
        if cx is None or cy is None:
            raise ConfigError("missing cx/cy", source=source)
        k = np.array([[data["fx"], 0, cx], [0, data["fy"], cy], [0, 0, 1]], dtype=np.float64)
    else:
        raise ConfigError(
            "no intrinsics found: expected fx, fy, cx, cy, a 3x3 K, intrinsic_matrix or camera_matrix",
            source=source,
        )
    assumed = width is None and height is None  # one size stated: the other is guessed, and both must match
    if width is None or height is None:
        width = width if width is not None else int(round(2 * k[0, 2] + 1))
        height = height if height is not None else int(round(2 * k[1, 2] + 1))
        log.info("%s: no image size given, assuming %dx%d", source, width, height)
    for key, value in (("width", width), ("height", height)):
        if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)) or not np.isfinite(value) or value != int(value):
            raise ConfigError(f"{key}: image size must be a whole number of pixels, got {value!r}", source=source)
    try:
        return Intrinsics(
            width=int(width),
            height=int(height),
            fx=float(k[0, 0]),
            fy=float(k[1, 1]),
            cx=float(k[0, 2]),
            cy=float(k[1, 2]),
            depth_unit_m=None if unit is None else float(unit),
            size_assumed=assumed,
        )
    except ConfigError as err:
        raise ConfigError(err.message, source=source) from None


def load_intrinsics(source: str | Path | dict | Intrinsics) -> Intrinsics:
    """Read intrinsics from plain JSON, Open3D PinholeCameraIntrinsic JSON or ROS camera_info YAML.

    Raises
    ------
    ConfigError
        Missing or malformed file, or non-positive focal lengths.
    """
    if isinstance(source, Intrinsics):
        return source
    if isinstance(source, dict):
        return _checked_intrinsics(source, "<intrinsics>")
    if not isinstance(source, (str, Path)):
        raise ConfigError(f"intrinsics must be a file path, a mapping or Intrinsics, got {type(source).__name__}", source="<intrinsics>")
    path = Path(source)
    _check_file(path, error=ConfigError)
    try:
        text = path.read_text(encoding="utf-8")
        data = json.loads(text, object_pairs_hook=_unique_keys) if path.suffix.lower() == ".json" else strict_yaml(text)
    except (ValueError, yaml.YAMLError, UnicodeDecodeError) as err:
        raise ConfigError(f"cannot parse intrinsics: {str(err).splitlines()[0]}", source=str(path)) from None
    except RecursionError:
        raise ConfigError("cannot parse intrinsics: nested too deeply", source=str(path)) from None
    return _checked_intrinsics(data, str(path))


def _unique_keys(pairs: list[tuple[str, Any]]) -> dict[str, Any]:
    """A JSON object's dict, or ValueError for a key given twice (json keeps the last silently)."""
    data = {}
    for key, value in pairs:
        if key in data:
            raise ValueError(f"duplicate key {key!r}")
        data[key] = value
    return data


def _checked_intrinsics(data: Any, source: str) -> Intrinsics:
    try:
        return _intrinsics_from_mapping(data, source)
    except ConfigError:
        raise
    except KeyError as err:
        raise ConfigError(f"malformed intrinsics: missing key {err}", source=source) from None
    except (TypeError, ValueError, OverflowError) as err:
        raise ConfigError(f"malformed intrinsics: {str(err).splitlines()[0]}", source=source) from None


# --------------------------------------------------------------------------- depth


def depth_to_points(depth_m: np.ndarray, intrinsics: Intrinsics) -> tuple[np.ndarray, np.ndarray]:
    """Deproject a (H, W) depth image in metres: x = (u - cx) z / fx, y = (v - cy) z / fy.

    Returns
    -------
    points : (N, 3) float64
        The valid pixels (finite, z > 0), row-major order.
    pixels : (N,) int64
        Their flat pixel index ``v * W + u``.
    """
    depth_m = np.asarray(depth_m, dtype=np.float64)
    h, w = depth_m.shape
    flat = depth_m.reshape(-1)
    pixels = np.flatnonzero(np.isfinite(flat) & (flat > 0))
    z = flat[pixels]
    u = (pixels % w).astype(np.float64)
    v = (pixels // w).astype(np.float64)
    x = (u - intrinsics.cx) * z / intrinsics.fx
    y = (v - intrinsics.cy) * z / intrinsics.fy
    return np.stack([x, y, z], axis=1), pixels.astype(np.int64)


def _depth_in_metres(depth: np.ndarray, unit: float | None, source: str) -> np.ndarray:
    metres = _depth_scaled(depth, unit, source)
    valid = metres[np.isfinite(metres) & (metres > 0)]
    if valid.size and np.median(valid) < MIN_PLAUSIBLE_DEPTH_M:
        raise GeometryError(
            f"depths have median {np.median(valid):.3g} m (depth unit {unit if unit is not None else 'default'}): "
            "implausibly close for a depth camera",
            source=source,
            hint="check the depth unit: --depth-unit or the intrinsics' depth_unit_m (float depth is in metres)",
        )
    return metres


def _depth_scaled(depth: np.ndarray, unit: float | None, source: str) -> np.ndarray:
    if depth.ndim == 3 and depth.shape[2] == 1:
        depth = depth[:, :, 0]
    if depth.ndim != 2:
        raise InputError(f"depth image must have one channel, got shape {depth.shape}", source=source)
    if depth.dtype == np.uint16 or depth.dtype == np.int32 or depth.dtype == np.uint32:
        return depth.astype(np.float64) * (unit if unit is not None else 0.001)
    if depth.dtype in (np.float32, np.float64):
        metres = depth.astype(np.float64) * (unit if unit is not None else 1.0)
        finite = metres[np.isfinite(metres) & (metres > 0)]
        if unit is None and finite.size and np.median(finite) > MAX_PLAUSIBLE_M:
            raise GeometryError(
                f"float depth with median {np.median(finite):.1f} is implausible in metres",
                source=source,
                hint="pass --depth-unit 0.001 for millimetres",
            )
        return metres
    raise InputError(
        f"unexpected depth dtype {depth.dtype}", source=source, hint="expected 16-bit integers or float metres"
    )


def _check_file(path: Path, error: type = InputError) -> None:
    try:
        mode = path.stat().st_mode
    except FileNotFoundError:
        raise error("no such file", source=str(path)) from None
    except OSError as err:
        raise error(f"cannot read: {err.strerror}", source=str(path)[:200]) from None
    if stat.S_ISDIR(mode):
        raise error("is a directory, expected a file", source=str(path))
    if not stat.S_ISREG(mode):  # a FIFO or a device would block or never end
        raise error("not a regular file", source=str(path))
    try:
        with open(path, "rb") as fh:
            head = fh.read(1)
    except OSError as err:
        raise error(f"cannot read: {err.strerror}", source=str(path)) from None
    if not head:
        raise error("empty file", source=str(path))


# --------------------------------------------------------------------------- scenes


def load_scene(
    source: str | Path | np.ndarray | Scene,
    color: str | Path | np.ndarray | None = None,
    intrinsics: str | Path | dict | Intrinsics | None = None,
    depth_unit_m: float | None = None,
) -> Scene:
    """Load a scene from a cloud file, a depth image (+ colour + intrinsics) or an array.

    Parameters
    ----------
    source : path or array
        ``.ply``, ``.pcd``, ``.xyz``/``.txt``, ``.npy`` (N, 3) cloud; a depth image (``.png``,
        ``.tif``) with ``intrinsics``; an (N, 3) array in metres; or a folder holding
        ``depth.png`` and ``intrinsics.json`` (and optionally ``color.png``) or one cloud file.
    color : path or (H, W, 3) uint8 array, optional
        Colour image registered with the depth image.
    intrinsics : path, dict or Intrinsics, optional
        Required for depth images; see :func:`load_intrinsics`.
    depth_unit_m : float, optional
        Metres per raw depth unit; overrides the intrinsics file. Default for integer depth: the
        intrinsics file's ``depth_unit_m``, else 0.001; float depth is metres (1.0) unless given.

    Raises
    ------
    InputError, ConfigError, GeometryError
        Missing, malformed or implausible input.
    """
    if isinstance(source, Scene):
        return source
    if depth_unit_m is not None:
        try:
            unit_ok = np.isfinite(float(depth_unit_m)) and float(depth_unit_m) > 0
        except (TypeError, ValueError):
            unit_ok = False
        if not unit_ok:
            raise ConfigError(f"depth unit must be a positive number of metres, got {depth_unit_m!r}", source="--depth-unit")
        depth_unit_m = float(depth_unit_m)
    if not isinstance(source, (str, Path)):
        pts = check_points(source)
        pts = pts[_finite_rows(pts)]
        _check_scale(pts, "<array>")
        return Scene(points=pts, path="<array>", kind="array", n_raw=int(np.asarray(source).size // 3))
    path = Path(source)
    if _is_dir(path):
        path, color, intrinsics = _resolve_folder(path, color, intrinsics)
    _check_file(path)
    suffix = path.suffix.lower()
    if suffix in IMAGE_SUFFIXES or (suffix == ".npy" and intrinsics is not None and not _npy_is_cloud(path)):
        if intrinsics is None:
            raise ConfigError(
                "a depth image needs camera intrinsics", source=str(path), hint="pass --intrinsics camera.json"
            )
        return _load_rgbd(path, color, load_intrinsics(intrinsics), depth_unit_m)
    if suffix not in CLOUD_SUFFIXES:
        raise InputError(
            f"unsupported file type {suffix!r}",
            source=str(path),
            hint="expected .ply, .pcd, .xyz, .npy or a depth image (.png, .tif) with --intrinsics",
        )
    if color is not None or depth_unit_m is not None:
        log.warning("%s: a colour image and a depth unit apply to depth images only; ignored for a cloud", path)
    colors = labels = pixels = None
    organised = None
    if suffix == ".pcd":
        points, colors, labels, organised = _read_pcd(path)
        kind = "pcd"
    elif suffix == ".ply":
        points, colors = _read_ply(path)
        kind = "ply"
    elif suffix == ".npy":
        points, kind = _read_npy(path), "npy"
    else:
        points, kind = _read_text_cloud(path), "xyz"
    n_raw = points.shape[0]
    finite = _finite_rows(points)
    if organised is not None:
        pixels = np.flatnonzero(finite).astype(np.int64)
    points = points[finite]
    colors = colors[finite] if colors is not None and colors.shape[0] == n_raw else None
    labels = labels[finite] if labels is not None else None
    _check_scale(points, str(path))
    est = image = None
    if organised is not None:
        est = _estimate_intrinsics(points, pixels, *organised)
        if colors is not None:
            image = np.zeros((organised[1] * organised[0], 3), dtype=np.uint8)
            image[pixels] = colors
            image = image.reshape(organised[1], organised[0], 3)
    if intrinsics is not None:
        est = load_intrinsics(intrinsics)
        if organised is not None:  # an organised cloud's own size replaces a guessed one
            est = _sized(est, organised[0], organised[1], str(path))
    return Scene(
        points=points,
        colors=colors,
        pixels=pixels,
        intrinsics=est,
        image=image,
        labels=labels,
        path=str(path),
        kind=kind,
        n_raw=int(n_raw),
    )


def _is_dir(path: Path) -> bool:
    """``path.is_dir()``, False where the path cannot even be looked at (a name too long):
    :func:`_check_file` then says why."""
    try:
        return path.is_dir()
    except OSError:
        return False


def _npy_is_cloud(path: Path) -> bool:
    """Whether an .npy file holds (N, 3) points (a cloud, whatever intrinsics come with it)
    rather than an (H, W) depth image."""
    try:
        shape = np.load(path, mmap_mode="r", allow_pickle=False).shape
    except (ValueError, OSError, EOFError):
        return False  # the depth reader reports what is wrong with it
    return len(shape) == 2 and shape[1] == 3


def _resolve_folder(folder: Path, color: Any, intrinsics: Any) -> tuple[Path, Any, Any]:
    depth = sorted(folder.glob("*depth*.png")) + sorted(folder.glob("*depth*.tif*"))
    if depth:
        if intrinsics is None:
            candidates = sorted(folder.glob("*intrinsics*.json")) + sorted(folder.glob("*camera_info*.yaml"))
            intrinsics = candidates[0] if candidates else None
        if color is None:
            colours = sorted(folder.glob("*colo*.png")) + sorted(folder.glob("*rgb*.png"))
            color = colours[0] if colours else None
        return depth[0], color, intrinsics
    clouds = [p for p in sorted(folder.iterdir()) if p.suffix.lower() in CLOUD_SUFFIXES - {".txt"}]
    if len(clouds) == 1:
        return clouds[0], color, intrinsics
    raise InputError(
        "folder holds no depth image and not exactly one cloud", source=str(folder), hint="name the file to use"
    )


PRINCIPAL_OFFSET_SHARE = 0.15  # without a stated size, a principal point this far (share of the image size) from the centre is refused


def _sized(intr: Intrinsics, width: int, height: int, source: str) -> Intrinsics:
    """``intr`` with the depth image's size when its file gave none (``size_assumed``: a
    principal point is rarely the exact centre, so ``2 cx + 1`` was only a guess); unchanged
    otherwise, so that a stated size that differs stays an error. A principal point more than
    ``PRINCIPAL_OFFSET_SHARE`` of the image from its centre means intrinsics for another
    resolution (1280x720 ones on a 640x480 image): an error."""
    if not intr.size_assumed or (width, height) == (intr.width, intr.height):
        return intr
    if abs(intr.cx - 0.5 * (width - 1)) > PRINCIPAL_OFFSET_SHARE * width or abs(intr.cy - 0.5 * (height - 1)) > PRINCIPAL_OFFSET_SHARE * height:
        raise ConfigError(
            f"the principal point ({intr.cx:g}, {intr.cy:g}) is far from the centre of the {width}x{height} depth image: "
            "intrinsics for another resolution?",
            source=source,
            hint="state the image's width and height in the intrinsics file",
        )
    return dataclasses.replace(intr, width=width, height=height, size_assumed=False)


def _load_rgbd(path: Path, color: Any, intr: Intrinsics, depth_unit_m: float | None) -> Scene:
    depth = read_image(path)
    unit = depth_unit_m if depth_unit_m is not None else intr.depth_unit_m
    if depth_unit_m is None and unit is not None and np.issubdtype(depth.dtype, np.floating):
        # An intrinsics file's depth unit is its camera's integer unit: float depth is metres.
        log.info("%s: float depth is in metres; the intrinsics' depth_unit_m %g is for integer depth", path, unit)
        unit = None
    depth_m = _depth_in_metres(depth, unit, str(path))
    h, w = depth_m.shape
    intr = _sized(intr, w, h, str(path))
    if (w, h) != (intr.width, intr.height):
        raise ConfigError(
            f"intrinsics are for {intr.width}x{intr.height} but the depth image is {w}x{h}", source=str(path)
        )
    image = None
    if color is not None:
        image = read_image(color) if isinstance(color, (str, Path)) else np.asarray(color)
        cname = str(color) if isinstance(color, (str, Path)) else "<color>"
        if image.ndim == 2:
            image = np.repeat(image[:, :, None], 3, axis=2)
        if image.ndim != 3 or image.shape[2] < 3:
            raise InputError(f"colour image must be (H, W, 3), got {image.shape}", source=cname)
        if image.shape[:2] != (h, w):
            raise InputError(
                f"colour image is {image.shape[1]}x{image.shape[0]} but depth is {w}x{h}", source=cname
            )
        if image.dtype == np.uint16:
            image = (image >> 8).astype(np.uint8)
        image = np.ascontiguousarray(image[:, :, :3].astype(np.uint8))
    return scene_from_depth(depth_m, intr, image, str(path))


def scene_from_depth(depth_m: np.ndarray, intrinsics: Intrinsics, image: np.ndarray | None = None, path: str = "<depth>") -> Scene:
    """A :class:`Scene` from an (H, W) depth image in metres (0 or NaN invalid) already in memory,
    with an optional registered (H, W, 3) uint8 colour image: what :func:`load_scene` does after reading.

    Raises
    ------
    GeometryError
        Implausible (non-metre) depths.
    """
    if not isinstance(intrinsics, Intrinsics):
        raise ConfigError(f"intrinsics: expected Intrinsics (see load_intrinsics), got {type(intrinsics).__name__}", source=path)
    depth_m = np.asarray(depth_m)
    if depth_m.ndim != 2:
        raise InputError(f"depth image must be (H, W), got shape {depth_m.shape}", source=path)
    intrinsics = _sized(intrinsics, depth_m.shape[1], depth_m.shape[0], path)
    if depth_m.shape != (intrinsics.height, intrinsics.width):
        raise ConfigError(
            f"intrinsics are for {intrinsics.width}x{intrinsics.height} but the depth image is {depth_m.shape[1]}x{depth_m.shape[0]}", source=path
        )
    if image is not None:
        image = np.asarray(image)
        if image.ndim != 3 or image.shape[:2] != depth_m.shape or image.shape[2] < 3:
            raise InputError(f"colour image must be (H, W, 3) like the depth {depth_m.shape[1]}x{depth_m.shape[0]}, got shape {image.shape}", source=path)
        image = np.ascontiguousarray(image[:, :, :3])
    points, pixels = depth_to_points(depth_m, intrinsics)
    _check_scale(points, path, from_depth=True)
    colors = image.reshape(-1, 3)[pixels] if image is not None else None
    h, w = np.shape(depth_m)
    return Scene(
        points=points,
        colors=colors,
        pixels=pixels,
        intrinsics=intrinsics,
        image=image,
        path=path,
        kind="rgbd",
        n_raw=int(h * w),
    )
