"""CLI verbs — Body model and depth recordings (thesis §5.2, §2.3): render, body show, body build."""
from __future__ import annotations

import argparse
import json
from pathlib import Path

from ._common import UserError, kv_rows, log, motion_opts, print_table

EXAMPLES = {'render': 'motionfusion render clip.amc --asf HDM_bd.asf --camera kinect1 --noise structured-light --imu thesis-ch6 -o seq.h5 --preview seq.png',
    'body': 'motionfusion body show --shape 2,-1 -o body.png\n  motionfusion body build --force   (needs the [body] extra)'}


def cmd_render(a) -> int:
    import numpy as np

    from ..body import load
    from ..body.recording import parse_shape, render_recording, save_preview, write_recording
    from ..io.formats import load_motion

    from ..io.atomic import check_new

    check_new([a.output, a.preview], force=a.force)
    m = load_motion(a.motion, asf=a.asf, rate=a.rate, bvh_unit=a.bvh_unit, bvh_up=a.bvh_up)
    if a.max_frames:
        m = m[: a.max_frames]
    body = load()
    rec = render_recording(m, body, parse_shape(a.shape, body), camera=a.camera, noise=a.noise, imu=a.imu,
                           seed=a.seed, floor=not a.no_floor)
    write_recording(a.output, rec, force=a.force, sources=[a.motion])
    log(f"wrote {a.output}")
    if a.preview:
        save_preview(a.preview, rec.depth, force=a.force, title=f"{Path(a.motion).name}: {a.camera}, {a.noise}")
        log(f"wrote {a.preview}")
    vis = np.nanmean(rec.visibility, axis=0)
    from ..body.model import PART_NAMES

    rows = [{"frames": rec.depth.shape[0], "size": f"{rec.intrinsics.width}x{rec.intrinsics.height}",
             "camera": rec.intrinsics.name, "noise": a.noise,
             "valid_pixels": round(float(np.isfinite(rec.depth).mean()), 4),
             **{f"visible_{p}": round(float(v), 3) for p, v in zip(PART_NAMES, vis)},
             "imu": ",".join(rec.imu.names) if rec.imu is not None else ""}]
    print_table(rows, a.format)
    return 0


def cmd_body_show(a) -> int:
    from ..body import load
    from ..body.recording import parse_shape, show_body

    body = load()
    phi = parse_shape(a.shape, body)
    show_body(a.output, body, phi, force=a.force)
    log(f"wrote {a.output}")
    V = body.shape(phi)
    print_table([{"vertices": V.shape[0], "height_m": round(float(V[:, 2].max() - V[:, 2].min()), 3),
                  "shape_sigma": a.shape or "0 (mean body)"}], a.format)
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
    motion_opts(sp)
    sp.add_argument("--shape", default=None, help="body shape: comma-separated σ of the first PCA components, or .npy φ")
    sp.add_argument("--camera", default="kinect1", help="kinect1 (640x480), kinect1-320, sr4000")
    sp.add_argument("--noise", default="structured-light", choices=("none", "structured-light", "tof"))
    sp.add_argument("--imu", default=None, help="also simulate virtual IMUs with this layout (e.g. thesis-ch6)")
    sp.add_argument("--max-frames", type=int, default=None, help="render only the first N frames")
    sp.add_argument("--no-floor", action="store_true", help="render the body alone (no floor plane)")
    sp.add_argument("--seed", type=int, default=0)
    sp.add_argument("-o", "--output", required=True)
    sp.add_argument("--preview", default=None, help="PNG strip of colour-coded depth frames")
    sp.add_argument("--force", action="store_true")

    bp = sub.add_parser("body", help="The parametric body model (thesis §5.2).",
                        description="The parametric body model (thesis §5.2).",
                        epilog="example:\n  " + EXAMPLES["body"], formatter_class=argparse.RawDescriptionHelpFormatter)
    bp.set_defaults(func=lambda a: bp.print_help() or 2)
    bsub = bp.add_subparsers(dest="body_verb", metavar="ACTION")
    sp = bsub.add_parser("show", help="Render the body of a given shape (front and side) as PNG.",
                         description="Render the body of a given shape (front and side) as PNG.",
                         epilog="example:\n  motionfusion body show --shape 2,-1 -o body.png",
                         formatter_class=argparse.RawDescriptionHelpFormatter)
    sp.set_defaults(func=cmd_body_show)
    sp.add_argument("--shape", default=None)
    sp.add_argument("-o", "--output", required=True)
    sp.add_argument("--force", action="store_true")
    sp.add_argument("--format", choices=("table", "csv", "json"), default="table")
    sp = bsub.add_parser("build", help="Rebuild the body model from anny (needs the [body] extra).",
                         description="Rebuild the body model by PCA over anny/MakeHuman bodies (needs "
                                     "pip install 'motionfusion[body]').",
                         epilog="example:\n  ANNY_CACHE_DIR=/tmp/anny_cache motionfusion body build --out body.npz",
                         formatter_class=argparse.RawDescriptionHelpFormatter)
    sp.set_defaults(func=cmd_body_build)
    sp.add_argument("--out", default=None)
    sp.add_argument("--force", action="store_true")

