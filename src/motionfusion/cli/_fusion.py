"""CLI helper — ``track --imu``: the depth + IMU fusion tracker (thesis ch. 6).

Not a verb group of its own: the depth tracker's ``track`` verb (:mod:`._tracking`) adds the
options with :func:`motionfusion.tracking.fusion.add_fusion_args` and hands over to
:func:`run_track_fused` when ``--imu`` is given.

IMU input: the recording's ``/imu`` group (``--imu`` without a value) or a separate IMU file
(``--imu FILE``: anything :func:`motionfusion.io.formats.load_imu` reads). When the stream has raw
acc/gyr (and mag), orientations are (re-)estimated by our filter
(:func:`motionfusion.sensors.orientation.orient_stream`), as a real system would; a stream with
orientations only uses them as they are. Clocks: time_depth = time_IMU + offset, the offset from
``--imu-offset``, else the calibration file's, else 0. Frames: ``--imu-calibration`` (a
:class:`~motionfusion.sensors.calibration.Calibration` JSON with the mounting corrections) or,
by default, estimated from the first ``--imu-still`` seconds with the pose the depth tracker finds
in the first frame (the person stands still facing the camera). The subject's ε̄ (eq. 6.6) comes
from the geodesic extrema of the frames of the same window.
"""
from __future__ import annotations

from ._common import UserError, log, print_table

__all__ = ["run_track_fused"]


def _read_stream(a):
    from ..errors import FormatError
    from ..io.formats import load_imu
    from ..io.hdf5 import read_imu_h5

    try:
        return read_imu_h5(a.sequence) if a.imu == "" else load_imu(a.imu)
    except (FormatError, KeyError) as e:
        src = a.sequence if a.imu == "" else a.imu
        raise UserError(f"{src}: no IMU data ({e}); render with --imu thesis-ch6 or pass --imu IMU_FILE") from None


def _eps_reference(seq, body, phi, db, opts, still_s):
    """ε̄ of eq. 6.6 from the frames of the first ``still_s`` seconds (at most 10), or None."""
    import numpy as np

    from ..errors import ParameterError
    from ..tracking.extrema import frame_grid, geodesic_extrema
    from ..tracking.inertial import extrema_reference
    from ..tracking.tracker import Tracker

    tr = Tracker(body, phi, db, seq.intrinsics, seq.pose, options=opts.tracker)
    t = seq.times
    n = int(min(10, max(1, np.sum(t <= t[0] + still_s))))
    geo = []
    for i in range(n):
        z = seq.frame(i)
        g = frame_grid(z, seq.intrinsics, tr.pose, tr.foreground(z), options=opts.tracker.extrema)
        if g is not None:
            geo.append(geodesic_extrema(z, seq.intrinsics, tr.pose, grid=g, label=False,
                                        options=opts.tracker.extrema).geodesic[:5])
    try:
        return extrema_reference(geo) if geo else None
    except ParameterError:
        log("warning: no frame at the start shows five geodesic extrema; ε (eq. 6.6) is not used")
        return None


def run_track_fused(a, seq, body, phi, db) -> int:
    """Run the fusion tracker for ``track --imu`` (see the module notes); returns the exit status."""
    import numpy as np

    from ..body.model import PART_NAMES
    from ..errors import ParameterError
    from ..sensors.calibration import Calibration
    from ..sensors.orientation import orient_stream
    from ..tracking.fusion import fusion_options, track_fused
    from ..tracking.imu_calibration import apply_imu_calibration, estimate_imu_calibration, imu_at_times
    from ..tracking.inertial import sensor_order
    from ..tracking.io import write_track
    from ..tracking.tracker import WINNERS, Tracker, TrackerOptions

    stream = _read_stream(a)
    if stream.acc is not None and stream.gyr is not None:
        stream = orient_stream(stream)
        log(f"IMU orientations estimated by our filter from raw acc/gyr{'/mag' if stream.mag is not None else ''}")
    elif stream.q is None:
        raise UserError(f"{a.imu or a.sequence}: the IMU stream has neither orientations nor acc + gyr")
    try:
        order = sensor_order(stream.names)
    except KeyError as e:
        raise UserError(f"IMU stream: {e} (the fusion needs the thesis-ch6 sensors)") from None
    t_imu = stream.times
    t_depth = seq.times
    cal = Calibration.read(a.imu_calibration) if a.imu_calibration else None
    offset = a.imu_offset if a.imu_offset is not None else (cal.offset_s if cal is not None else 0.0)
    opts = fusion_options(mode=a.fusion, tracker=TrackerOptions(mode=getattr(a, "mode", "fusion")))
    stand = None
    if cal is None:
        r0 = Tracker(body, phi, db, seq.intrinsics, seq.pose, options=opts.tracker).step(seq.frame(0))
        if r0.failed:
            raise UserError(f"{a.sequence}: no person in the first depth frame; cannot calibrate the IMUs "
                            f"(pass --imu-calibration)")
        stand = r0.channels
        win = (t_imu + offset >= t_depth[0]) & (t_imu + offset <= t_depth[0] + a.imu_still)
        if win.sum() < 3:
            raise UserError(f"the IMU recording does not cover the first {a.imu_still} s of the depth sequence "
                            f"(check --imu-offset)")
        try:
            cal = estimate_imu_calibration(stream.q[win], stream.names, body, stand, phi=phi, offset_s=offset,
                                           max_spread_deg=15.0)
        except ParameterError as e:
            raise UserError(f"IMU calibration: {e}") from None
        log(f"IMU calibration from {a.imu_still} s of standing: earth yaw {cal.meta['yaw_deg']:.1f}°")
    q_world = apply_imu_calibration(stream.q, stream.names, cal)[:, order]
    q = imu_at_times(q_world, t_imu, t_depth, offset_s=offset)
    missing = int(np.sum(~np.all(np.isfinite(q), axis=(1, 2))))
    if missing:
        log(f"warning: {missing} depth frames lie outside the IMU recording (tracked by depth only)")
    eps_ref = _eps_reference(seq, body, phi, db, opts, a.imu_still)
    res = track_fused(seq, body, phi, db, q, options=opts, eps_ref=eps_ref, calibration_pose=stand,
                      q_calibration=q[0] if stand is not None else None, progress=True)
    res.meta["imu_calibration"] = cal.to_dict()
    res.meta["imu_source"] = a.imu or a.sequence
    write_track(a.output, res, body=body, force=a.force, sources=[a.sequence, a.posedb] + ([a.imu] if a.imu else []))
    log(f"wrote {a.output}")
    if a.preview:  # the depth tracker's preview + the IMUs and which lookup won
        from ..viz.fusion import save_fusion_preview

        save_fusion_preview(a.preview, seq, res, body, q, force=a.force, max_frames=a.preview_frames)
        log(f"wrote {a.preview}")
    if a.rrd:
        from ..viz.fusion import save_fusion_rerun

        save_fusion_rerun(a.rrd, seq, res, body, q, force=a.force)
        log(f"wrote {a.rrd}")
    ok = ~res.failed
    vis = np.nanmean(res.visibility[ok], axis=0) if ok.any() else np.full(5, np.nan)
    lk = res.meta["fusion"]["lookup"]
    row = {"frames": res.n_frames, "failed": int(res.failed.sum()), "lost": int(res.lost.sum()),
           "fps": round(float(res.n_frames / max(res.seconds.sum(), 1e-9)), 1), "fusion": a.fusion,
           "lookup_depth": lk.count("depth"), "lookup_inertial": lk.count("inertial"),
           "imu_offset_s": round(float(offset), 4), "earth_yaw_deg": round(float(cal.meta.get("yaw_deg", np.nan)), 2),
           "energy_mm": round(float(np.nanmean(res.energy) * 1000), 2) if ok.any() else float("nan"),
           **{f"won_{w}": int(np.sum(res.winner == i)) for i, w in enumerate(WINNERS) if w != "none"},
           **{f"visible_{p}": round(float(v), 3) for p, v in zip(PART_NAMES, vis)}}
    print_table([row], a.format)
    return 0
