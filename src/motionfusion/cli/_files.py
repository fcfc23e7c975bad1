"""CLI verbs — Files: info, convert, simulate-imu."""
from __future__ import annotations

from pathlib import Path

from ._common import UserError, count_arg, kv_rows, log, motion_opts, print_table, seed_arg  # noqa: F401 (count_arg, seed_arg: re-exported)

EXAMPLES = {'info': 'motionfusion info ../shared/data/mocap_hdm05_cut/amc/squat1Reps/HDM_bd_squat1Reps_001_120.amc\n  motionfusion info ../shared/data/depth_kinect_skeltrack/ --size 640x480',
    'convert': 'motionfusion convert clip.amc clip.bvh --asf HDM_bd.asf\n  motionfusion convert clip.bvh clip.amc --target-asf HDM_bd.asf\n  motionfusion convert depth_pngs/ seq.h5 --camera kinect1 --rate 30\n  motionfusion convert seq.h5 depth_pngs_out/',
    'simulate-imu': 'motionfusion simulate-imu clip.amc --asf HDM_bd.asf --sensors thesis-ch3 -o clip_imu.h5 --plot clip_imu.png'}


def _apply_bone_map(motion, path) -> None:
    """``--bone-map MAP.json``: part → bone overrides, kept in the skeleton's meta where
    :mod:`motionfusion.bodyparts` (sensor presets, retargeting by part) finds them."""
    if path:
        from ..bodyparts import load_bone_map, skeleton_parts

        motion.skeleton.meta["bone_map"] = load_bone_map(path)
        skeleton_parts(motion.skeleton)  # a bone the skeleton lacks is an error now, naming the bones


def _bone_map_opt(sp) -> None:
    sp.add_argument("--bone-map", metavar="MAP.json",
                    help='JSON {"part": "bone"} naming the bones of body parts the name rules miss '
                         '(parts: pelvis, lower_back, mid_back, upper_back, neck, head, clavicle_l, upper_arm_l, '
                         'forearm_l, hand_l, thigh_l, shank_l, foot_l, toes_l, … _r)')


def _describe_sharded(path) -> dict:
    """`info` of a sharded database folder (`db build --shard-clips`): what the folder holds."""
    from ..retrieval.shards import ShardedDatabase

    db = ShardedDatabase(path)
    labels = [c.label for c in db.clips]
    return {"file": str(path), "format": "folder", "kind": "sharded database", "shards": len(db.shards),
            "clips": len(db.clips), "frames": int(db.n_frames), "classes": len(set(labels)),
            "label_column": db.label_column, "layout": db.layout, "sensors": " ".join(db.sensor_names),
            "features": " ".join(db.feature_names), "rate_hz": db.rate}


def cmd_info(a) -> int:
    from ..io.formats import describe
    from ..retrieval.shards import is_sharded

    if is_sharded(a.file):
        d = _describe_sharded(a.file)
    else:
        d = describe(a.file, asf=a.asf, camera=a.camera, size=a.size, depth_scale=a.depth_scale, c3d_up=a.c3d_up)
    if a.format == "table":
        print_table(kv_rows(d))
    else:
        print_table([d], a.format)
    return 0


def cmd_convert(a) -> int:
    from ..io.atomic import check_new
    from ..io.formats import load_motion, save_motion
    from ._depth import cmd_convert_depth, is_depth_convert

    if is_depth_convert(a.input, a.output):
        return cmd_convert_depth(a)
    check_new([a.output], force=a.force)
    m = load_motion(a.input, asf=a.asf, rate=a.rate, bvh_unit=a.bvh_unit, bvh_up=a.bvh_up)
    _apply_bone_map(m, a.bone_map)
    written = save_motion(a.output, m, force=a.force, target_asf=a.target_asf, bvh_unit=a.bvh_unit,
                          bvh_up=a.bvh_up)
    for w in written:
        log(f"wrote {w}")
    if str(a.output).lower().endswith(".amc") and not any(str(w).lower().endswith(".asf") for w in written):
        # an AMC holds no skeleton: say which ASF reads it back (guess_asf may find another one)
        asf = a.target_asf or a.asf or "the input's ASF"
        log(f"{a.output} holds poses only: read it with its skeleton, --asf {asf}")
    print_table([{"input": a.input, "output": str(written[-1]), "frames": m.n_frames, "rate_hz": m.rate}], a.format)
    return 0


#: longest rest simulate-imu prepends (s): filters settle in seconds; more only costs memory
MAX_REST_S = 600.0


def cmd_simulate_imu(a) -> int:
    import numpy as np

    from ..io.atomic import atomic_path, check_new, check_suffix
    from ..io.formats import load_motion
    from ..sensors.noise import NoiseModel
    from ..sensors.virtual import simulate_imu

    from ..io.formats import imu_output_format, save_imu

    out_fmt = imu_output_format(a.output)  # -o sim.png: refused before the work (exit 2)
    out = check_new([a.output, a.plot], force=a.force)[0]
    check_suffix(a.plot, (".png",), "the figure (PNG)")
    from ..errors import check_positive

    smooth_hz = check_positive("--smooth-hz", a.smooth_hz, allow_zero=True) or None  # 0: raw differences
    noise = NoiseModel().scaled(a.noise) if a.noise else None
    from ..io._text import fmt_suffix

    from ..io.bids import is_bids_motion

    bids = is_bids_motion(a.motion)
    if fmt_suffix(a.motion) == ".c3d" or bids:  # markers: a C3D file or a BIDS motion recording with POS
        from ..errors import FormatError
        from ..io.c3d import read_c3d
        from ..sensors.layouts import marker_groups
        from ..sensors.virtual import simulate_imu_from_markers

        if bids:
            from ..io.bids import read_bids_markers

            import warnings as _w

            try:
                with _w.catch_warnings(record=True) as unit_notes:
                    _w.simplefilter("always")
                    mk = read_bids_markers(a.motion)  # an IMU recording (no POS channels) is refused here
                for w in unit_notes:  # e.g. "declared in 'm' but evidently 'mm'": one line, no source line
                    log(f"motionfusion simulate-imu: warning: {w.message}")
            except FormatError as e:
                if "no POS channels" not in str(e):
                    raise
                raise UserError(f"{a.motion}: a BIDS recording of IMUs, not of markers or a motion: there is "
                                "nothing to simulate (its sensors are real; see `motionfusion info`)") from None
        if a.rest_before:
            raise UserError(f"{a.motion}: --rest-before works on motions (AMC, BVH, HDF5), not on marker "
                            "trajectories")
        if not a.markers:
            what = "a BIDS motion recording of markers" if bids else "a C3D file holds markers"
            raise UserError(f"{a.motion}: {what}; name the marker groups of the sensors with "
                            "--markers hdm05-ch3 (or a JSON file {sensor: [markers…]})")
        if not bids:
            mk = read_c3d(a.motion, up=a.c3d_up, progress=True)
        groups = marker_groups(a.markers)
        labels_of = {k: v["markers"] if isinstance(v, dict) else v for k, v in groups.items()}  # v: labels or placed
        for sensor, labels in labels_of.items():
            for lab in labels:
                mk.index(lab)  # KeyError names the missing marker and the file
        m = None
        import warnings

        from ..sensors.virtual import RigidityWarning

        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always", RigidityWarning)
            s = simulate_imu_from_markers(mk, mk.rate, groups, smooth_hz=smooth_hz, noise=noise,
                                          rng=np.random.default_rng(a.seed),
                                          max_gap_s=check_positive("--max-gap", a.max_gap, allow_zero=True))
        for w in caught:  # a non-rigid marker group: one line on stderr, the run goes on
            if issubclass(w.category, RigidityWarning):
                log(f"motionfusion simulate-imu: warning: {a.motion}: {w.message}")
            else:
                warnings.warn_explicit(w.message, w.category, w.filename, w.lineno)
        s.bones = [f"markers:{'+'.join(v)}" for v in labels_of.values()]
        a.sensors = a.markers
    else:
        m = load_motion(a.motion, asf=a.asf, rate=a.rate, bvh_unit=a.bvh_unit, bvh_up=a.bvh_up)
        _apply_bone_map(m, a.bone_map)
        if a.rest_before:
            if not 0 <= a.rest_before <= MAX_REST_S:
                raise UserError(f"--rest-before: expected 0–{MAX_REST_S:g} s of rest, got {a.rest_before:g}")
            m = m.with_rest(a.rest_before)
        s = simulate_imu(m, a.sensors, smooth_hz=smooth_hz, noise=noise, rng=np.random.default_rng(a.seed),
                         progress=True)
    if s.n_samples > 100_000:
        log(f"writing {out} ({s.n_samples} samples) …")
    with atomic_path(out, force=a.force) as tmp:  # the container appears only once the figure is drawn too
        save_imu(tmp, s, motion=m, force=True, sources=[a.motion], fmt=out_fmt)  # .h5 container or .csv
        if a.plot:
            from ..viz.imu import plot_imu

            plot_imu(s, a.plot, title=f"{Path(a.motion).name}: virtual IMUs ({a.sensors})", force=a.force)
    log(f"wrote {out}" + (f" and {a.plot}" if a.plot else ""))
    rows = []
    for i, n in enumerate(s.names):
        rows.append({"sensor": n, "bone": s.bones[i], "samples": s.n_samples, "rate_hz": s.rate,
                     "mean_|acc|_m/s2": float(np.nanmean(np.linalg.norm(s.acc[:, i], axis=-1))),
                     "max_|gyr|_rad/s": float(np.nanmax(np.linalg.norm(s.gyr[:, i], axis=-1)))})
    print_table(rows, a.format)
    return 0


def register(sub, verb) -> None:
    """Add this module's verbs to the ``motionfusion`` sub-parsers (``verb`` adds one verb)."""
    sp = verb("info", "Show what a file holds: skeleton, markers, sensors; frames, rate, duration, units.", cmd_info)
    sp.add_argument("file")
    sp.add_argument("--asf", help="ASF skeleton of an AMC file (default: found next to it)")
    sp.add_argument("--c3d-up", choices=("z", "y", "x"), default="z",
                    help="vertical axis of a C3D lab frame, mapped to our z-up world (default z)")
    from ._depth import depth_opts

    depth_opts(sp)

    sp = verb("convert", "Convert a motion between AMC, BVH and the HDF5 container; depth frames between image "
                         "files (16-bit PNG, raw uint16, .npy) and the container.", cmd_convert)
    sp.add_argument("input")
    sp.add_argument("output")
    motion_opts(sp)
    depth_opts(sp)
    sp.add_argument("--target-asf", help="ASF skeleton to write AMC for a BVH/HDF5 input (rotations copied by bone "
                                         "name, else by body part: the ASF root is the BVH's hips)")
    _bone_map_opt(sp)
    sp.add_argument("--force", action="store_true", help="overwrite existing outputs")

    sp = verb("simulate-imu", "Simulate virtual IMUs (q, acc, gyr, mag) on a motion (thesis §2.2.5).",
              cmd_simulate_imu)
    sp.add_argument("motion")
    motion_opts(sp)
    sp.add_argument("--sensors", default="thesis-ch3",
                    help="layout preset (thesis-ch3, thesis-ch4, thesis-ch6, tautges2011) or a JSON layout file")
    _bone_map_opt(sp)
    sp.add_argument("--markers", default=None,
                    help="for C3D input: marker groups of the sensors (preset hdm05-ch3, plug-in-gait, or a JSON file)")
    sp.add_argument("--max-gap", type=float, default=0.2,
                    help="for marker input: fill gaps (fewer than 3 markers of a group seen) up to this long, s "
                         "(default 0.2; longer gaps give NaN for that sensor)")
    sp.add_argument("--c3d-up", choices=("z", "y", "x"), default="z",
                    help="vertical axis of the C3D lab frame, mapped to our z-up world (default z)")
    sp.add_argument("-o", "--output", required=True,
                    help="output: .h5/.hdf5 (container with the motion) or .csv (motionfusion.io.imu_csv layout)")
    sp.add_argument("--plot", help="also write a PNG figure of the signals")
    sp.add_argument("--smooth-hz", type=float, default=10.0,
                    help="zero-phase low-pass cut-off before differencing, Hz (default 10, as db build and templates "
                         "learn; 0: off)")
    sp.add_argument("--noise", type=float, default=0.0, help="add sensor noise, scaled (1 = Xsens-MTx-like)")
    sp.add_argument("--seed", type=seed_arg, default=0, help="random seed of the noise")
    sp.add_argument("--rest-before", type=float, default=0.0, metavar="SECONDS",
                    help="prepend this much rest in the first pose (motion input; the stored motion gets it too), "
                         "as real recordings start with the subject standing still — an orientation filter run on "
                         "the output then settles before the movement")
    sp.add_argument("--force", action="store_true", help="overwrite existing outputs")

