"""CLI verbs — Body model and depth recordings (thesis §5.2, §2.3): render, body show, body build."""
from __future__ import annotations

import json
from pathlib import Path

from ._common import UserError, action, count_arg, kv_rows, log, motion_opts, print_table, seed_arg, verb_group

EXAMPLES = {'render': 'motionfusion render clip.amc --asf HDM_bd.asf --camera kinect1 --noise structured-light --imu thesis-ch6 -o seq.h5 --preview seq.png\n  motionfusion render clip.amc --camera-azimuth 90 --camera-distance 2.5 --body subject.obj -o side.h5',
    'body': 'motionfusion body show --shape 2,-1 -o body.png\n  motionfusion body build --force   (needs the [body] extra)'}


def cmd_render(a) -> int:
    import numpy as np

    from ..body import load
    from ..body.model import PART_NAMES
    from ..body.recording import CameraPlacement, read_body, render_to_file
    from ..shape.io import load_shape_arg
    from ..io.atomic import check_new, check_suffix
    from ..io.formats import load_motion
    from ..viz.depth import save_depth_strip

    check_suffix(a.output, (".h5", ".hdf5"), "the depth recording (HDF5)")
    check_suffix(a.preview, (".png",), "the preview (PNG)")
    check_new([a.output, a.preview], force=a.force)
    m = load_motion(a.motion, asf=a.asf, rate=a.motion_rate, bvh_unit=a.bvh_unit, bvh_up=a.bvh_up)
    if a.max_frames:
        m = m[: a.max_frames]
    body = load()
    if a.body and a.shape:
        raise UserError("--body and --shape both give the body's shape; pass one")
    phi, rest, source = (read_body(a.body, body) if a.body else (load_shape_arg(a.shape, body), None, ""))
    placement = CameraPlacement(a.camera_azimuth, a.camera_distance, a.camera_height)
    rec = render_to_file(a.output, m, body, phi, force=a.force, sources=[a.motion] + ([a.body] if a.body else []),
                         camera=a.camera, noise=a.noise, placement=placement, imu=a.imu, seed=a.seed,
                         floor=not a.no_floor, rate=a.rate, mesh=a.mesh, body_vertices=rest, body_source=source,
                         progress=True)
    log(f"wrote {a.output}")
    if a.preview:
        save_depth_strip(a.preview, rec.sequence, force=a.force,
                         title=f"{Path(a.motion).name}: {a.camera}, {a.noise}, {rec.rate:g} Hz")
        log(f"wrote {a.preview}")
    vis = np.nanmean(rec.visibility, axis=0) if np.isfinite(rec.visibility).any() else np.full(len(PART_NAMES), np.nan)
    rows = [{"frames": len(rec), "rate_hz": rec.rate, "size": f"{rec.intrinsics.width}x{rec.intrinsics.height}",
             "camera": rec.intrinsics.name, "noise": a.noise, "mesh": rec.meta.get("mesh", ""),
             "valid_pixels": round(float(rec.meta["valid_fraction"]), 4),
             **{f"visible_{p}": round(float(v), 3) for p, v in zip(PART_NAMES, vis)},
             "imu": ",".join(rec.imu.names) if rec.imu is not None else ""}]
    print_table(rows, a.format)
    return 0


def cmd_body_show(a) -> int:
    import numpy as np

    from ..body import load
    from ..body.recording import body_views
    from ..shape.io import load_shape_arg
    from ..io.atomic import check_new, check_suffix
    from ..viz.depth import save_body_views

    check_suffix(a.output, (".png",), "the body views (PNG)")
    check_new([a.output], force=a.force)
    body = load()
    phi = load_shape_arg(a.shape, body)
    V = body.shape(phi)
    h = float(V[:, 2].max() - V[:, 2].min())
    save_body_views(a.output, body_views(body, phi), force=a.force,
                    title=f"body model, height {h:.2f} m, φ = {np.round(np.asarray(phi)[:4], 3).tolist()}…")
    log(f"wrote {a.output}")
    print_table([{"vertices": V.shape[0], "height_m": round(h, 3), "shape_sigma": a.shape or "0 (mean body)"}],
                a.format)
    return 0


def depth_opts(sp) -> None:
    """Options of verbs that read depth files (``info``, ``convert``)."""
    sp.add_argument("--camera", default=None,
                    help="depth files: intrinsics preset (kinect1, kinect1-320, sr4000) or JSON file (default: the "
                         "file's own, else a preset of the frame size)")
    sp.add_argument("--size", default=None, help="raw uint16 depth frames: WIDTHxHEIGHT (e.g. 640x480)")
    sp.add_argument("--depth-scale", type=float, default=1000.0,
                    help="integer depth files (PNG, raw, .npy), in and out: units per metre (1000 = mm; TUM RGB-D 5000)")


def _folder_like(path) -> bool:
    p = Path(path)
    return str(path).endswith(("/", "\\")) or p.is_dir() or p.suffix == ""


def is_depth_convert(src, dst) -> bool:
    """``convert`` of depth data: a depth image input (folder, glob, PNG, raw, .npy), or a container
    with ``/depth`` going to a PNG folder or (without ``/motion``) to another container."""
    from ..io._text import fmt_suffix
    from ..io.depth import is_depth_input

    if is_depth_input(src):
        return True
    if fmt_suffix(src) in (".h5", ".hdf5") and Path(src).is_file():
        import h5py

        try:
            with h5py.File(src, "r") as f:
                has_depth, has_motion = "depth" in f, "motion" in f
        except OSError:
            return False
        return has_depth and (_folder_like(dst) or not has_motion)
    return False


def cmd_convert_depth(a) -> int:
    """``motionfusion convert`` for depth: DEPTH_INPUT → out.h5, or seq.h5 / DEPTH_INPUT → PNG folder."""
    from ..io._text import fmt_suffix
    from ..io.atomic import check_new, check_suffix
    from ..io.depth import read_depth, write_depth_h5, write_depth_pngs

    to_folder = _folder_like(a.output)
    if not to_folder and fmt_suffix(a.output) not in (".h5", ".hdf5"):
        raise UserError(f"{a.output}: depth converts to the HDF5 container (.h5) or to a folder of 16-bit PNGs "
                        "(a path without extension or ending in /)")
    if not to_folder:
        check_new([a.output], force=a.force)
    seq = read_depth(a.input, camera=a.camera, size=a.size, depth_scale=a.depth_scale, rate=a.rate)
    if to_folder:
        paths = write_depth_pngs(a.output, seq, depth_scale=a.depth_scale, force=a.force, progress=True)
        log(f"wrote {len(paths)} PNG frames to {a.output}")
    else:
        write_depth_h5(a.output, seq, force=a.force, sources=[a.input], progress=True)
        log(f"wrote {a.output}")
    print_table([{"input": a.input, "output": a.output, "frames": len(seq),
                  "size": f"{seq.intrinsics.width}x{seq.intrinsics.height}", "camera": seq.intrinsics.name,
                  "rate_hz": seq.rate}], a.format)
    return 0


def cmd_body_build(a) -> int:
    try:
        from ..body import build
    except ImportError as e:
        raise UserError(f"body build needs the optional extra: pip install 'motionfusion[body]' ({e})") from None
    argv = ["--force"] if a.force else []
    if a.out:
        argv += ["--out", a.out]
    return build.main(argv)


def register(sub, verb) -> None:
    """Add this module's verbs to the ``motionfusion`` sub-parsers (``verb`` adds one verb)."""
    sp = verb("render", "Render a motion on the body model into a depth sequence with ground truth (+ virtual IMUs).",
              cmd_render)
    sp.add_argument("motion")
    sp.add_argument("--asf", help="ASF skeleton of an AMC file (default: found next to it)")
    sp.add_argument("--motion-rate", "--fps", dest="motion_rate", type=float,
                    help="frame rate of an AMC file in Hz (default: from its name, else 120)")
    sp.add_argument("--bvh-unit", type=float, default=0.01, help="metres per BVH length unit (default 0.01: cm)")
    sp.add_argument("--bvh-up", choices=("y", "z"), default="y", help="up axis of BVH files (default y)")
    sp.add_argument("--shape", default=None, help="body shape: comma-separated σ of the first PCA components, "
                    "a .npy φ, or a SHAPE.h5 from shape fit")
    sp.add_argument("--body", default=None,
                    help="a subject's body: rest-pose .obj/.ply mesh in the full mesh's vertex order, or a shape "
                         ".h5 with /shape/phi")
    sp.add_argument("--camera", default="kinect1",
                    help="kinect1 (640x480), kinect1-320, sr4000, or an intrinsics JSON file")
    sp.add_argument("--rate", type=float, default=None,
                    help="depth frame rate in Hz (default: the camera's, 30 for the Kinect v1); the motion is "
                         "resampled to it")
    sp.add_argument("--camera-azimuth", type=float, default=0.0,
                    help="degrees around the body, counter-clockwise from above: 0 in front, 90 at its left side")
    sp.add_argument("--camera-distance", type=float, default=3.2, help="horizontal distance from the body [m]")
    sp.add_argument("--camera-height", type=float, default=1.1, help="camera height above the floor [m]")
    sp.add_argument("--mesh", choices=("full", "decimated"), default="full",
                    help="body mesh rendered (default full; the truth vertices are the decimated mesh's)")
    sp.add_argument("--noise", default="structured-light", choices=("none", "structured-light", "tof"))
    sp.add_argument("--imu", default=None, help="also simulate virtual IMUs with this layout (e.g. thesis-ch6), "
                    "as a real recording: sensor noise on acc/gyr/mag, q estimated from them by our filter (ENU)")
    sp.add_argument("--max-frames", type=count_arg, default=None, help="render only the first N frames of the motion, at its own rate (a 120 Hz clip's first "
                         "120 frames are 1 s: 30 depth frames at 30 Hz)")
    sp.add_argument("--no-floor", action="store_true", help="render the body alone (no floor plane)")
    sp.add_argument("--seed", type=seed_arg, default=0)
    sp.add_argument("-o", "--output", required=True)
    sp.add_argument("--preview", default=None, help="PNG strip of colour-coded depth frames")
    sp.add_argument("--force", action="store_true")

    bsub = verb_group(sub, "body", "The parametric body model (thesis §5.2).", EXAMPLES["body"])
    sp = action(bsub, "show", "Render the body of a given shape (front and side) as PNG.", cmd_body_show,
                "motionfusion body show --shape 2,-1 -o body.png")
    sp.add_argument("--shape", default=None, help="σ of the first PCA components, a .npy φ, or a SHAPE.h5")
    sp.add_argument("-o", "--output", required=True)
    sp.add_argument("--force", action="store_true")
    sp.add_argument("--format", choices=("table", "csv", "json"), default="table")
    sp = action(bsub, "build", "Rebuild the body model from anny (needs the [body] extra).", cmd_body_build,
                "ANNY_CACHE_DIR=/tmp/anny_cache motionfusion body build --out body.npz",
                description="Rebuild the body model by PCA over anny/MakeHuman bodies (needs "
                            "pip install 'motionfusion[body]').")
    sp.add_argument("--out", default=None)
    sp.add_argument("--force", action="store_true")

