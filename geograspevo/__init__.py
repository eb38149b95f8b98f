"""GeoGraspEvo: geometric grasping points for 2- to 5-finger grippers from one RGB-D view.

The public API, in pipeline order::

    import geograspevo as gge
    scene = gge.load_scene("depth.png", color="color.png", intrinsics="camera.json")
    gripper = gge.load_gripper("allegro")
    result = gge.detect(scene, gripper, seed=0)
    result.to_dict()

Names are imported on first use, so that ``geograspevo --help`` starts fast.
"""

from __future__ import annotations

import importlib

__version__ = "0.1.0"

_EXPORTS = {
    "load_scene": "io",
    "load_intrinsics": "io",
    "scene_from_depth": "io",
    "Scene": "io",
    "Intrinsics": "io",
    "load_gripper": "gripper",
    "list_grippers": "gripper",
    "GripperSpec": "gripper",
    "FingerSpec": "gripper",
    "detect": "pipeline",
    "grasp_object": "pipeline",
    "DetectParams": "params",
    "FilterParams": "params",
    "VeilParams": "params",
    "PlaneParams": "params",
    "ClusterParams": "params",
    "ObjectParams": "params",
    "RankingWeights": "params",
    "DetectResult": "result",
    "ObjectResult": "result",
    "Grasp": "result",
    "Contact": "result",
    "GeoGraspError": "errors",
    "InputError": "errors",
    "ConfigError": "errors",
    "GeometryError": "errors",
}

__all__ = list(_EXPORTS)


def __getattr__(name: str):
    if name in _EXPORTS:
        value = getattr(importlib.import_module(f".{_EXPORTS[name]}", __name__), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'geograspevo' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))
