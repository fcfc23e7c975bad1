"""Options are keyword-only (``def f(x, y, *, option=...)``) in the public API, and stay so.

For every public function and class defined in a public module of the rooms below (names without
a leading underscore; classes: their constructor and public methods), a parameter with a default
that can still be passed by position must be listed in :data:`POSITIONAL` with the reason. Those are
*data* the function works on that happen to have a default (an optional array, the camera pose
next to the intrinsics, the body shape φ, a slice of the data), not options. Parameter records
(dataclasses and NamedTuples: ``*Options``, ``*Params``, models, results) keep positional
constructors; their alternate constructors are listed.
"""
from __future__ import annotations

import dataclasses
import importlib
import inspect
import pkgutil

import pytest

ROOMS = ("retrieval", "tracking", "evaluation", "templates", "sensors", "features", "shape", "body", "reconstruction")

_POSE = "the camera pose (camera → world), data beside the intrinsics"
_PHI = "the body shape φ the model is evaluated at (data; None = the mean body)"
_PHI_CH = "the body shape φ and the channels χ the model is evaluated at (data)"
_PENDING = "an option, still passed by position at many call sites (to be converted with them)"

#: qualified name → {parameter: reason}
POSITIONAL: dict[str, dict[str, str]] = {
    "motionfusion.retrieval.database.Database.features": {"start": "slice of the data", "stop": "slice of the data"},
    "motionfusion.retrieval.shards.ShardedDatabase.features": {"start": "slice of the data",
                                                               "stop": "slice of the data"},
    "motionfusion.retrieval.database.bundled_database": {"out": "the file it writes (None: the cache)"},
    "motionfusion.retrieval.dtw.subsequence_dtw": {"X": "the query (None when C is given)",
                                                   "Y": "the document (None when C is given)"},
    "motionfusion.retrieval.dtw.dtw": {"X": "the first sequence (None when C is given)",
                                       "Y": "the second sequence (None when C is given)"},
    "motionfusion.tracking.fusion.FusionTracker.step": {"q_imu": "this frame's IMU orientations (data)"},
    "motionfusion.tracking.fusion.track_fused": {"q_imu": "the IMU orientations (data)"},
    "motionfusion.tracking.fusion.SensorRig.build": {"phi": _PHI},
    "motionfusion.tracking.tracker.Tracker.__init__": {"pose": _POSE},
    "motionfusion.tracking.tracker.Tracker.lookup": {"pred": "the predicted extrema (data)"},
    "motionfusion.tracking.tracker.Tracker.step": {"heading": "this frame's external front direction (data)"},
    "motionfusion.tracking.posedb.build_posedb": {"phi": _PHI},
    "motionfusion.tracking.posedb.PoseDatabase.hypothesis": {"centre": "measured body centre (data)",
                                                             "head": "measured head position (data)",
                                                             "rest_root": "rest root position (data)"},
    "motionfusion.tracking.extrema.frame_grid": {"pose": _POSE, "mask": "the foreground mask (data)"},
    "motionfusion.tracking.extrema.geodesic_extrema": {"pose": _POSE, "mask": "the foreground mask (data)"},
    "motionfusion.evaluation.tracking.joint_errors": {"truth_q": "the true orientations (data)"},
    "motionfusion.evaluation.tracking.semantic_joints": {"rotations": "the bone rotations (data)"},
    "motionfusion.evaluation.orientation.orientation_rmse": {"movement": "the samples to score (data mask)"},
    "motionfusion.evaluation.orientation.rmse_deg": {"mask": "the samples to score (data mask)"},
    "motionfusion.evaluation.orientation.rest_inclination": {"rest": "a precomputed rest mask (data)"},
    "motionfusion.evaluation.orientation.neighbour_rest_drift": {"rest": "a precomputed rest mask (data)"},
    "motionfusion.evaluation.calibration.rigid_fit": {"weights": "per-point weights (data)"},
    "motionfusion.templates.costs.MaskedCost.matrix": {"start": "slice of the data", "stop": "slice of the data"},
    "motionfusion.templates.evaluation.columns": {"full": "the feature set indexed (data)",
                                                  "subset": "the feature set looked up (data)"},
    "motionfusion.sensors.depth_camera.depth_to_points": {"pose": _POSE},
    "motionfusion.sensors.depth_camera.points_to_pixels": {"pose": _POSE},
    "motionfusion.sensors.depth_camera.points_to_depth": {"pose": _POSE},
    "motionfusion.sensors.depth_camera.CameraIntrinsics.from_fov": {
        p: "alternate constructor of the CameraIntrinsics record" for p in ("vfov_deg", "near", "far", "name")},
    "motionfusion.sensors.raster.render_depth": {"pose": _POSE},
    "motionfusion.sensors.raster.pixel_normals": {"pose": _POSE},
    "motionfusion.sensors.depth.segment_foreground": {"pose": _POSE},
    "motionfusion.sensors.depth.floor_mask": {"pose": _POSE},
    "motionfusion.sensors.point_cloud.PointCloud.from_depth": {"pose": _POSE},
    "motionfusion.sensors.orientation.estimate_orientation": {"mag": "the magnetometer samples (data)"},
    "motionfusion.reconstruction.knowledge.KnowledgeBase.prepare": {"skeleton": "the output skeleton the poses are expanded on (data)"},
    "motionfusion.reconstruction.knowledge.Prepared.build": {"skeleton": "the output skeleton the poses are expanded on (data)"},
    "motionfusion.reconstruction.online.Reconstructor.step": {"acc_prev": "the previous sample's accelerations (data)",
                                                             "q_now": "this sample's orientations (data)"},
    "motionfusion.sensors.virtual.simulate_imu": {"sensors": _PENDING},
    "motionfusion.sensors.virtual.marker_frame": {"reference": "the reference marker configuration (data)"},
    "motionfusion.features.segmentation.jumps_from_contacts": {"a_filtered": "the filtered acceleration norm (data)"},
    "motionfusion.shape.clouds.person_cloud": {"pose": _POSE},
    "motionfusion.body.model.BodyModel.load": {"path": "the file to read (None: the bundled model)"},
    "motionfusion.body.model.load": {"path": "the file to read (None: the bundled model)"},
    "motionfusion.body.model.BodyModel.mesh": {"which": "the key of the getter (body.mesh('full'))"},
    "motionfusion.body.model.BodyModel.shape": {"phi": _PHI},
    "motionfusion.body.model.BodyModel.joints": {"phi": _PHI},
    "motionfusion.body.model.BodyModel.bone_tails": {"phi": _PHI},
    "motionfusion.body.model.BodyModel.rest_normals": {"phi": _PHI},
    "motionfusion.body.model.BodyModel.skeleton": {"phi": _PHI},
    "motionfusion.body.model.BodyModel.pose": {"phi": _PHI_CH, "channels": _PHI_CH},
    "motionfusion.body.model.BodyModel.jacobian_pose": {"phi": _PHI_CH, "channels": _PHI_CH},
    "motionfusion.body.model.BodyModel.jacobian_shape": {"phi": _PHI_CH, "channels": _PHI_CH},
    "motionfusion.body.retarget.retarget": {"phi": _PHI},
    "motionfusion.body.retarget.retarget_world": {"phi": _PHI},
    "motionfusion.body.recording.body_views": {"phi": _PHI},
    "motionfusion.body.recording.render_recording": {"phi": _PHI},
    "motionfusion.body.recording.render_to_file": {"phi": _PHI},
    "motionfusion.body.build.build": {"out": "the file it writes (None: the bundled path)"},
    "motionfusion.body.build.main": {"argv": "the command line (None: sys.argv)"},
}


def _is_record(cls) -> bool:
    return dataclasses.is_dataclass(cls) or (issubclass(cls, tuple) and hasattr(cls, "_fields"))


def _callables():
    """{qualified name: callable} of the public functions, constructors and methods of the rooms."""
    out = {}
    for room in ROOMS:
        pkg = importlib.import_module(f"motionfusion.{room}")
        for info in pkgutil.iter_modules(pkg.__path__):
            if info.name.startswith("_"):
                continue
            mod = importlib.import_module(f"{pkg.__name__}.{info.name}")
            for name, obj in vars(mod).items():
                if name.startswith("_") or getattr(obj, "__module__", None) != mod.__name__:
                    continue
                if inspect.isfunction(obj):
                    out[f"{mod.__name__}.{name}"] = obj
                elif inspect.isclass(obj):
                    if not _is_record(obj) and "__init__" in vars(obj):
                        out[f"{mod.__name__}.{name}.__init__"] = obj.__init__
                    for m, v in vars(obj).items():
                        if not m.startswith("_") and (inspect.isfunction(v) or isinstance(v, (classmethod, staticmethod))):
                            out[f"{mod.__name__}.{name}.{m}"] = getattr(obj, m)
    return out


CALLABLES = _callables()


def _positional_defaults(fn) -> list[str]:
    sig = inspect.signature(fn)
    return [p.name for p in sig.parameters.values()
            if p.name not in ("self", "cls") and p.default is not p.empty
            and p.kind in (p.POSITIONAL_ONLY, p.POSITIONAL_OR_KEYWORD)]


def test_found_the_public_api():
    assert len(CALLABLES) > 400
    assert "motionfusion.retrieval.search.retrieve" in CALLABLES
    assert "motionfusion.tracking.fusion.FusionTracker.__init__" in CALLABLES


@pytest.mark.parametrize("name", sorted(CALLABLES))
def test_options_are_keyword_only(name):
    left = set(_positional_defaults(CALLABLES[name])) - set(POSITIONAL.get(name, {}))
    assert not left, (f"{name}: options {sorted(left)} can be passed by position; put them after a `*` "
                      f"(or list them in POSITIONAL with the reason if they are data)")


def test_exemptions_are_still_needed():
    stale = {n: sorted(set(ps) - set(_positional_defaults(CALLABLES[n])))
             for n, ps in POSITIONAL.items() if n in CALLABLES}
    stale = {n: ps for n, ps in stale.items() if ps}
    missing = sorted(n for n in POSITIONAL if n not in CALLABLES)
    assert not stale and not missing, f"POSITIONAL lists parameters that are keyword-only or gone: {stale} {missing}"
