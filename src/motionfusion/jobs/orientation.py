"""Whole jobs for the CLI, file to file with their figures (IMU orientation, thesis §2.2).

* :func:`orient_file` — ``motionfusion orient IMU_FILE --method ours -o OUT.h5``;
* :func:`evaluate_orientation_files` — ``motionfusion evaluate-orientation TRIALS… [--out DIR]``:
  BROAD's metrics per trial and method, one error-over-time figure per trial;
* :func:`evaluate_body_worn` — the body-worn sanity checks on the qmt recording, with a figure.

The metrics are in :mod:`motionfusion.evaluation.orientation`, the figures in
:mod:`motionfusion.viz.orientation`.
"""
from __future__ import annotations

import math
import time
from pathlib import Path

import numpy as np

from ..errors import ParameterError
from ..evaluation.orientation import _nanmax, body_sanity, evaluate_trial, load_reference_results, warmup
from ..io.formats import load_imu
from ..sensors.imu import ImuStream
from ..sensors.orientation import METHODS, orient_stream
from ..viz.orientation import plot_body_sanity, plot_orientation_errors

__all__ = ["orient_file", "evaluate_orientation_files", "evaluate_body_worn"]


def orient_file(in_path, out_path, *, method: str = "ours", force: bool = False, use_mag: bool = True,
                **params) -> ImuStream:
    """The ``orient`` job: read an IMU log, estimate every sensor's orientation, write HDF5.

    The output is the project container (:func:`motionfusion.io.hdf5.write_h5`, group
    ``imu``) with the input's ``acc``/``gyr``/``mag`` and the estimated ``q`` (sensor → ENU,
    ``frame="ENU"``); written atomically, never over an existing file unless ``force``.
    BROAD inputs get BROAD's sensor profile for ``"ours"`` unless ``params`` say otherwise.

    Returns the written stream.
    """
    from ..io.broad import BROAD_SENSOR_PARAMS, is_broad
    from ..io.hdf5 import write_h5

    stream = load_imu(in_path)
    t = stream.t
    p = dict(params)
    if method == "ours" and str(in_path).lower().endswith((".hdf5", ".h5")) and is_broad(in_path):
        p = {**BROAD_SENSOR_PARAMS, **p}
    out = orient_stream(stream, method=method, t=t, use_mag=use_mag, **p)
    out.meta["orientation_params"] = p
    if t is not None:
        out.meta["time_stamps_irregular"] = bool(np.ptp(np.diff(t)) > 1e-3 * np.median(np.diff(t))) if len(t) > 2 else False
    write_h5(out_path, imu=out, force=force, sources=[in_path])
    return out


def evaluate_orientation_files(paths, *, methods=("ours", "vqf", "fusion"), out_dir=None,
                               params=None, use_sensor_params: bool = True,
                               reference_dir=None, force: bool = False, progress=None) -> list:
    """The ``evaluate-orientation`` job: BROAD trials in, table and figures out.

    Parameters
    ----------
    paths : sequence of path
        BROAD trial files (HDF5).
    methods : sequence of str or str
        Estimators to compare (a comma-separated string is accepted).
    out_dir : path, optional
        Folder for one PNG per trial (``<trial>_orientation_error.png``, error over time per
        method); created if missing. ``None`` writes no figures.
    params, use_sensor_params
        See :func:`evaluate_trial`.
    reference_dir : path, optional
        BROAD's ``reference_results`` folder; default: next to the first trial. Its TAGP
        Madgwick/Mahony values are added as rows with ``method="madgwick_ref"``/
        ``"mahony_ref"`` (no timing).
    force : bool
        Overwrite existing figures.
    progress : callable, optional
        Called with a message per trial (the CLI passes a stderr logger).

    Returns
    -------
    list of dict
        Rows as in :func:`evaluate_trial`, trials in the given order.

    Raises
    ------
    FormatError
        For a file that is not a BROAD trial (naming the file).
    """
    from ..io.broad import read_broad

    if isinstance(methods, str):
        methods = [m.strip() for m in methods.split(",") if m.strip()]
    for m in methods:
        if m not in METHODS:
            raise ParameterError(f"methods: unknown orientation estimator {m!r} (choose from {', '.join(METHODS)})")
    paths = [Path(p) for p in paths]
    if not paths:
        raise ParameterError("paths: no trial files given")
    if reference_dir is None:
        reference_dir = paths[0].parent / "reference_results"
    refs = load_reference_results(reference_dir) if Path(reference_dir).is_dir() else {}
    if out_dir is not None:
        out_dir = Path(out_dir)
        out_dir.mkdir(parents=True, exist_ok=True)
    table = []
    for p in paths:
        trial = read_broad(p)
        if progress:
            progress(f"{trial.name}: {', '.join(methods)}")
        rows, errs = evaluate_trial(trial, methods=methods, params=params, use_sensor_params=use_sensor_params,
                                    keep_errors=True)
        table += rows
        for name in ("madgwick", "mahony"):
            if name in refs and trial.name in refs[name]:
                table.append({"trial": trial.name, "method": f"{name}_ref", **refs[name][trial.name],
                              "samples_per_s": math.nan, "seconds": math.nan,
                              "n_samples": int(trial.movement.size), "n_movement": int(trial.movement.sum())})
        if out_dir is not None:
            plot_orientation_errors(trial.stream.times, errs, out_dir / f"{trial.name}_orientation_error.png",
                                    movement=trial.movement, title=trial.name, force=force)
    return table


def evaluate_body_worn(path, *, methods=("ours", "vqf"), out_dir=None, force: bool = False,
                       params=None) -> list:
    """Run 6-D estimators on the qmt body-worn recording and apply :func:`body_sanity`.

    Returns one row per method with the worst segment's rest inclination (median and p95,
    deg), the worst neighbour drift (deg/min) and the throughput; writes
    ``body_worn_sanity.png`` to ``out_dir`` if given.
    """
    from ..io.qmt_mat import read_qmt_mat

    params = params or {}
    stream = read_qmt_mat(path)
    if "ours" in methods:
        warmup()
    rows, results = [], {}
    for m in methods:
        t0 = time.perf_counter()
        o = orient_stream(stream, method=m, use_mag=False, **params.get(m, {}))
        dt = time.perf_counter() - t0
        chk = body_sanity(o)
        results[m] = (o, chk)
        inc = chk["rest_inclination"]
        dr = [v["max_deg_per_min"] for v in chk["rest_drift"].values() if np.isfinite(v["max_deg_per_min"])]
        rows.append({"method": m,
                     "rest_incl_median_worst_deg": _nanmax(v["median"] for v in inc.values()),
                     "rest_incl_p95_worst_deg": _nanmax(v["p95"] for v in inc.values()),
                     "rest_drift_worst_deg_per_min": max(dr) if dr else math.nan,
                     "rest_drift_median_deg_per_min": float(np.median(dr)) if dr else math.nan,
                     "samples_per_s": stream.n_samples * stream.n_sensors / dt})
    if out_dir is not None:
        out_dir = Path(out_dir)
        out_dir.mkdir(parents=True, exist_ok=True)
        plot_body_sanity({m: r[1] for m, r in results.items()}, out_dir / "body_worn_sanity.png", force=force)
    return rows
