"""CLI verbs — IMU orientation (thesis §2.2): orient, evaluate-orientation."""
from __future__ import annotations


from ._common import log, print_table

EXAMPLES = {'orient': 'motionfusion orient ../shared/data/imu_broad/02_undisturbed_slow_rotation_B.hdf5 --method ours -o q.h5',
    'evaluate-orientation': 'motionfusion evaluate-orientation ../shared/data/imu_broad/*.hdf5 --methods ours,vqf,fusion --out orientation_eval/'}


def cmd_orient(a) -> int:
    import numpy as np

    from ..jobs.orientation import orient_file

    from ..io.formats import imu_output_format, save_imu

    if imu_output_format(a.output) == "csv":  # -o q.csv: the CSV layout of motionfusion.io.imu_csv (q, acc, gyr, mag)
        import tempfile
        from pathlib import Path

        from ..io.atomic import check_new

        check_new([a.output], force=a.force)
        with tempfile.TemporaryDirectory(dir=Path(a.output).resolve().parent) as d:
            s = orient_file(a.imu_file, Path(d) / "q.h5", method=a.method, use_mag=not a.no_mag)
        save_imu(a.output, s, force=a.force)
    else:
        s = orient_file(a.imu_file, a.output, method=a.method, force=a.force, use_mag=not a.no_mag)
    log(f"wrote {a.output} (q: sensor → ENU, method {a.method})")
    rows = []
    for i, n in enumerate(s.names):
        up = s.q[:, i]
        ok = np.isfinite(up).all(axis=1)
        rows.append({"sensor": n, "samples": s.n_samples, "rate_hz": round(s.rate, 3),
                     "valid_q_fraction": round(float(ok.mean()), 4), "frame": s.frame})
    print_table(rows, a.format)
    return 0


def cmd_evaluate_orientation(a) -> int:
    from ..jobs.orientation import evaluate_orientation_files

    rows = evaluate_orientation_files(a.files, methods=a.methods, out_dir=a.out, force=a.force, progress=log)
    if a.out:
        log(f"wrote error-over-time figures to {a.out}")
    keep = ("trial", "method", "total_rmse_deg", "heading_rmse_deg", "inclination_rmse_deg", "samples_per_s")
    print_table([{k: r.get(k) for k in keep} for r in rows], a.format)
    return 0


def register(sub, verb) -> None:
    """Add this module's verbs to the ``motionfusion`` sub-parsers (``verb`` adds one verb)."""
    sp = verb("orient", "Estimate sensor orientations (sensor → ENU) from raw acc/gyr/mag (thesis §2.2.1–2.2.2).",
              cmd_orient)
    sp.add_argument("imu_file", help="BROAD .hdf5, motionfusion .h5 (/imu), IMU .csv, or qmt .mat")
    sp.add_argument("--method", choices=("ours", "vqf", "vqf_offline", "fusion", "madgwick"), default="ours")
    sp.add_argument("-o", "--output", required=True, help="output: .h5/.hdf5 (container) or .csv")
    sp.add_argument("--no-mag", action="store_true", help="6-D mode: ignore the magnetometer")
    sp.add_argument("--force", action="store_true")

    sp = verb("evaluate-orientation", "Orientation error (total, heading, inclination RMSE) on BROAD trials.",
              cmd_evaluate_orientation)
    sp.add_argument("files", nargs="+")
    sp.add_argument("--methods", default="ours,vqf,fusion")
    sp.add_argument("--out", default=None, help="folder for one error-over-time PNG per trial")
    sp.add_argument("--force", action="store_true", help="overwrite figures of an earlier run")

