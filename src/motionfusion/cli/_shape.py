"""CLI verbs — personal body shape (thesis §5.2.3–5.2.4): scan, shape fit, evaluate-shape, body sample."""
from __future__ import annotations

import argparse
import json
from pathlib import Path

from ._common import UserError, action, kv_rows, log, print_table, seed_arg, verb_group

EXAMPLES = {
    "scan": "motionfusion scan --body BODY.obj -o scan.h5 --camera kinect1 --noise structured-light "
            "--pose-jitter 15 --seed 1",
    "shape": "motionfusion shape fit scan.h5 -o shape.h5 --plot fit.png\n"
             "  motionfusion shape fit front.png back.png --camera kinect1 -o shape.h5\n"
             "  motionfusion shape fit front.obj back.obj --cloud-frame camera -o shape.h5",
    "evaluate-shape": "motionfusion evaluate-shape shape.h5 --truth BODY.obj --format json --plot error.png",
}


def _check_suffixes(output=None, plot=None, output_exts=(".h5", ".hdf5"), what="the HDF5 file"):
    from ..io.atomic import check_suffix

    check_suffix(output, output_exts, what)
    check_suffix(plot or None, (".png",), "the figure (PNG)")


def _check_new(paths, force):
    from ..io.atomic import check_new

    check_new([p or None for p in paths], force=force)


def _body_arg(text, body):
    """--body: a mesh file (full-mesh vertex order) or a shape (σ syntax / .npy / SHAPE.h5)."""
    from ..shape.io import load_shape_arg

    if text and Path(text).suffix.lower() in (".obj", ".ply"):
        from ..body.sample import read_mesh
        from ..errors import FormatError

        V = read_mesh(text)
        if V.shape != (body.full.n_vertices, 3):
            raise FormatError(text, f"expected the body model's full mesh ({body.full.n_vertices} vertices in its "
                                    f"order), got {V.shape[0]} vertices")
        return None, V
    return load_shape_arg(text, body), None


def cmd_scan(a) -> int:
    from ..body import load
    from ..shape.scan import scan_body, write_scan

    _check_suffixes(a.output, what="the scan (HDF5)")
    _check_new([a.output], a.force)
    body = load()
    phi, V = _body_arg(a.body, body)
    log(f"scan: rendering {a.views} views of {a.body} ({a.camera}, {a.noise}, jitter {a.pose_jitter}°)")
    sc = scan_body(body, phi=phi, rest_vertices=V, views=a.views, camera=a.camera, noise=a.noise,
                   jitter_deg=a.pose_jitter, seed=a.seed, label=str(a.body))
    write_scan(a.output, sc, force=a.force, sources=[a.body] if V is not None else [])
    log(f"wrote {a.output}")
    import numpy as np

    print_table([{"views": sc.depth.shape[0], "size": f"{sc.intrinsics.width}x{sc.intrinsics.height}",
                  "noise": a.noise, "jitter_deg": a.pose_jitter,
                  "valid_pixels": [round(float(np.isfinite(d).mean()), 3) for d in sc.depth],
                  "facing_deg": [round(float(f), 1) for f in sc.facing]}], a.format)
    return 0


def _floats(opt: str, text: str, n: int | None = None, what: str = "numbers") -> list[float]:
    """A comma-separated option of finite numbers (``--facing 0,180``), ``n`` of them if given."""
    import math

    try:
        vals = [float(x) for x in text.split(",") if x.strip()]
    except ValueError:
        raise UserError(f"{opt}: expected comma-separated {what}, got {text!r}") from None
    if not all(math.isfinite(v) for v in vals):
        raise UserError(f"{opt}: values must be finite, got {text!r}")
    if n is not None and len(vals) != n:
        raise UserError(f"{opt}: expected {n} {what}, got {len(vals)} ({text!r})")
    return vals


def _views_from_inputs(a):
    """(views, inputs, scan or None) from SCAN.h5 or K depth / cloud files."""
    import math

    import numpy as np

    from ..shape.clouds import level_camera_pose, person_cloud, person_from_points, read_points_file
    from ..shape.fit import View

    if len(a.inputs) == 1 and Path(a.inputs[0]).suffix.lower() in (".h5", ".hdf5"):
        from ..io import hdf5
        from ..shape.clouds import views_from_depth
        from ..shape.scan import read_scan

        with hdf5.open_checked(a.inputs[0]) as f:
            is_scan = "scan" in f
        if not is_scan:
            raise UserError(f"{a.inputs[0]}: not a scan (no /scan group); give two depth images or clouds instead")
        sc = read_scan(a.inputs[0])
        facing = sc.facing if a.facing is None else _floats("--facing", a.facing, sc.depth.shape[0],
                                                            "angles in degrees, one per view")
        names = [f"{a.inputs[0]}#view{k}" for k in range(sc.depth.shape[0])]
        return views_from_depth(sc.depth, sc.intrinsics, sc.pose, facing, names=names), names, sc
    K = len(a.inputs)
    if K < 1:
        raise UserError("shape fit: give SCAN.h5 or the depth images / clouds of the views")
    facing = ([360.0 * k / K for k in range(K)] if a.facing is None
              else _floats("--facing", a.facing, K, "angles in degrees, one per view"))
    facing = [f - 360.0 if f > 180 else f for f in facing]
    if not (math.isfinite(a.unit) and a.unit > 0):
        raise UserError(f"--unit: expected metres per cloud-file unit > 0 (0.001 for mm), got {a.unit!r}")
    center_w = _floats("--camera-center", a.camera_center, 3, "coordinates x,y,z in metres")
    views = []
    rng = np.random.default_rng(0)
    for k, path in enumerate(a.inputs):
        ext = Path(path).suffix.lower()
        if ext in (".obj", ".ply"):
            P = read_points_file(path, unit=a.unit, frame=a.cloud_frame)
            P, fl = person_from_points(P, name=path, return_floor=True)
            center = level_camera_pose().t if a.cloud_frame == "camera" else np.asarray(center_w)
            views.append(View(P, center, facing=facing[k], name=path, meta={"floor": fl}))
        else:
            from ..io.depth import read_depth

            seq = read_depth(path, camera=a.camera)
            pose = seq.pose if seq.pose is not None else level_camera_pose()
            P, fl = person_cloud(seq.frame(0), seq.intrinsics, pose, rng=rng, name=path, return_floor=True)
            views.append(View(P, pose.t, facing=facing[k], name=path, meta={"floor": fl}))
    return views, list(a.inputs), None


def cmd_shape_fit(a) -> int:
    import numpy as np

    from ..body import load
    from ..shape.fit import FitOptions, fit_shape
    from ..shape.io import write_shape

    _check_suffixes(a.output, a.plot, what="the shape (HDF5)")
    _check_new([a.output, a.plot], a.force)
    body = load(n_shape=a.n_shape)
    views, inputs, sc = _views_from_inputs(a)
    log(f"shape fit: {len(views)} views, " + ", ".join(f"{v.points.shape[0]} points" for v in views))
    opt = FitOptions(method=a.method, point_only=a.point_only)
    r = fit_shape(body, views, options=opt, progress=True)
    r.meta["camera"] = a.camera
    write_shape(a.output, r, force=a.force)
    log(f"wrote {a.output}")
    if a.plot:
        from ..viz.shape import fit_figure

        posed = [body.pose(r.phi, r.poses[k], mesh="decimated").vertices for k in range(len(views))]
        fit_figure(a.plot, [v.points for v in views], posed, body.decimated.faces,
                   title=f"shape fit: residual {r.residual_mm:.1f} mm", force=a.force)
        log(f"wrote {a.plot}")
    row = r.summary()
    row["height_m"] = round(float(np.ptp(r.rest_vertices[:, 2])), 3)
    if a.format == "json":
        print(json.dumps(row))
    else:
        print_table(kv_rows(row), a.format)
    return 0


def cmd_evaluate_shape(a) -> int:
    import numpy as np

    from ..body import load
    from ..evaluation.shape import evaluate_shape
    from ..shape.io import read_shape

    _check_suffixes(plot=a.plot)
    _check_new([a.plot], a.force)
    r = read_shape(a.shape)
    body = load(n_shape=r.n_shape)
    tp = Path(a.truth)
    if tp.suffix.lower() in (".h5", ".hdf5"):
        from ..shape.scan import read_scan

        V = np.asarray(read_scan(tp).truth.get("rest_vertices"))
        if V.ndim != 2:
            raise UserError(f"{tp}: the scan holds no truth rest mesh")
    else:
        from ..body.sample import read_mesh
        from ..errors import FormatError

        V = read_mesh(tp)
        if V.shape != (body.full.n_vertices, 3):
            raise FormatError(tp, f"expected the body model's full mesh ({body.full.n_vertices} vertices), "
                                  f"got {V.shape[0]}")
    ev = evaluate_shape(body, r.phi, V)
    out = {k: round(float(v), 3) for k, v in ev.items() if isinstance(v, float)}
    out["per_part"] = {p: {k: round(float(x), 3) for k, x in s.items()} for p, s in ev["per_part"].items()}
    out["vertices"] = int(V.shape[0])
    if a.plot:
        from ..viz.shape import error_figure

        error_figure(a.plot, V, body.full.faces, ev["errors_mm"], title=f"{Path(a.shape).name} vs {tp.name}",
                     stats=out, force=a.force)
        log(f"wrote {a.plot}")
    if a.format == "json":
        print(json.dumps(out))
    else:
        rows = [{"part": "all", **{k: out[k] for k in ("mean_mm", "std_mm", "max_mm")}},
                {"part": "all without head", "mean_mm": out["mean_mm_no_head"], "std_mm": out["std_mm_no_head"],
                 "max_mm": out["max_mm_no_head"]}]
        rows += [{"part": p, **s} for p, s in out["per_part"].items()]
        print_table(rows, a.format)
    return 0


def cmd_body_sample(a) -> int:
    from ..body import load

    _check_suffixes(a.output, output_exts=(".obj", ".ply"), what="the body mesh (OBJ or PLY)")
    _check_new([a.output], a.force)
    try:
        from ..body.sample import sample_body, write_mesh

        body = load()
        b = sample_body(a.seed, body=body)
    except ImportError as e:
        raise UserError(f"body sample needs the optional extra: pip install 'motionfusion[body]' ({e})") from None
    comments = [f"motionfusion body sample --seed {a.seed}: anny {b.meta.get('anny_version')}, full mesh, "
                "standard pose, metres, z up, facing +x",
                "phenotypes " + json.dumps({k: round(v, 4) for k, v in b.phenotypes.items()}),
                "local_changes " + json.dumps({k: round(v, 4) for k, v in b.local_changes.items()})]
    write_mesh(a.output, b.vertices, body.full.faces, comments=comments, force=a.force)
    log(f"wrote {a.output}")
    row = {"seed": a.seed, "sex": b.sex, "height_m": round(b.height, 3), "vertices": int(b.vertices.shape[0]),
           **{k: round(v, 3) for k, v in b.phenotypes.items()}}
    print_table([row] if a.format != "table" else kv_rows(row), a.format)
    return 0


def register(sub, verb) -> None:
    """Add this module's verbs (and ``body sample`` under the existing ``body`` group)."""
    sp = verb("scan", "Render the calibration views of one body (full mesh, sensor noise, pose jitter) with "
                      "the exact truth, as test material for `shape fit`.", cmd_scan)
    sp.add_argument("--body", required=True,
                    help="a rest-pose mesh (OBJ/PLY, full-mesh vertex order, e.g. from `body sample`) or a "
                         "shape: σ of the first PCA components ('2,-1'), .npy φ or SHAPE.h5")
    sp.add_argument("--camera", default="kinect1", help="kinect1 (640x480), kinect1-320, sr4000")
    sp.add_argument("--noise", default="structured-light", choices=("none", "structured-light", "tof"))
    sp.add_argument("--pose-jitter", type=float, default=15.0, help="how roughly the user matches the "
                    "calibration pose, degrees (arms ±J, legs ±2J/3, the turn ±J; default 15)")
    sp.add_argument("--views", type=int, default=2, help="number of views K (2: front/back, 4: every 90°)")
    sp.add_argument("--seed", type=seed_arg, default=0)
    sp.add_argument("-o", "--output", required=True)
    sp.add_argument("--force", action="store_true")

    gsub = verb_group(sub, "shape", "Personal body shape from depth images (thesis §5.2.3).", EXAMPLES["shape"])
    sp = action(gsub, "fit", "Fit shape φ and one pose per view to SCAN.h5 or K depth images / clouds.", cmd_shape_fit,
                EXAMPLES["shape"],
                description="Fit the body model's shape φ (shared) and one pose per view to the depth views of a "
                            "person turning in front of one camera (Levenberg-Marquardt ICP on the point/plane "
                            "energy of thesis eq. 5.8).")
    sp.add_argument("inputs", nargs="+", help="SCAN.h5, or FRONT BACK [...]: depth images (16-bit PNG, raw, .npy) "
                                              "or PLY/OBJ clouds, one per view")
    sp.add_argument("--camera", default=None, help="camera preset or intrinsics JSON of depth images")
    sp.add_argument("--facing", default=None, help="body facing per view in degrees, comma-separated "
                                                   "(default 0,180 for two views: front, back)")
    sp.add_argument("--cloud-frame", default="camera", choices=("camera", "world"),
                    help="frame of PLY/OBJ clouds: camera (x right, y down, z forward; default) or world (z up)")
    sp.add_argument("--camera-center", default="0,0,0", help="camera centre x,y,z of world-frame clouds (m)")
    sp.add_argument("--unit", type=float, default=1.0, help="metres per cloud-file unit (0.001 for mm)")
    sp.add_argument("--n-shape", type=int, default=13, help="number of shape components R (default 13)")
    sp.add_argument("--method", default="lm", choices=("lm", "gd"),
                    help="lm: Levenberg-Marquardt (default); gd: the thesis's conditioned gradient descent")
    sp.add_argument("--point-only", action="store_true", help="no point-to-plane term")
    sp.add_argument("-o", "--output", required=True)
    sp.add_argument("--plot", default=None, help="PNG of the fitted body over the clouds")
    sp.add_argument("--force", action="store_true")
    sp.add_argument("--format", choices=("table", "csv", "json"), default="table")

    sp = verb("evaluate-shape", "Compare a fitted shape with the true body (thesis §5.2.4, Table 5.1): "
                                "vertex-to-vertex errors after pose compensation, with and without the head, "
                                "per body part.", cmd_evaluate_shape)
    sp.add_argument("shape", help="SHAPE.h5 from `shape fit`")
    sp.add_argument("--truth", required=True, help="the true rest-pose mesh (OBJ/PLY, full-mesh order) or SCAN.h5")
    sp.add_argument("--plot", default=None, help="PNG of the body coloured by error (like Figure 5.7)")
    sp.add_argument("--force", action="store_true")

    # `body sample` joins the `body` group of cli/_depth.py
    bp = sub.choices.get("body")
    if bp is not None:
        acts = [x for x in bp._actions if isinstance(x, argparse._SubParsersAction)]
        if acts:
            sp = action(
                acts[0], "sample", "Draw a random adult body from anny (not on the PCA space; needs the [body] extra).",
                cmd_body_sample, "motionfusion body sample --seed 7 -o body7.obj",
                description="Draw a random adult body from anny with phenotypes and local changes, NOT projected "
                            "onto the PCA space (a test subject the model cannot reproduce exactly). The PCA's "
                            "own seeds are refused; --seed alone reproduces a body.")
            sp.add_argument("--seed", type=seed_arg, required=True)
            sp.add_argument("-o", "--output", required=True, help="OBJ or PLY")
            sp.add_argument("--force", action="store_true")
            sp.add_argument("--format", choices=("table", "csv", "json"), default="table")
