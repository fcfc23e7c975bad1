"""CLI verbs — Motion reconstruction from a few body-worn sensors (thesis §3.5): kb build, reconstruct,
evaluate-motion.

The knowledge base has a verb of its own (``kb build``) rather than ``db build --for-reconstruction``:
it holds different things (every frame's pose and the features of several sensor layouts, no
labels or DTW features) in a different HDF5 group, and needs no label column — a folder of BVH
files is enough.
"""
from __future__ import annotations

import json
from pathlib import Path

from ._common import UserError, count_arg, kv_rows, log, print_table

EXAMPLES = {
    "kb": "motionfusion kb build ../shared/data/mocap_hdm05_cut/labels.csv --actor-column actor -o kb.h5\n"
          "  motionfusion kb build '../shared/data/mocap_bandai_namco_1/*walk*.bvh' -o bandai_walk_kb.h5",
    "reconstruct": "motionfusion reconstruct imu.h5 --db kb.h5 --sensors tautges2011 --features ghat -o motion.bvh\n"
                   "  motionfusion reconstruct imu.h5 --db kb.h5 -o motion.bvh --preview motion.mp4\n"
                   "  motionfusion reconstruct sub-01_tracksys-imu_motion.tsv --db kb.h5 --features a --mounting estimate "
                   "-o rec.h5\n"
                   "  motionfusion reconstruct my_imus.csv --db kb.h5 --sensor-map map.json -o rec.bvh   "
                   "# map.json: {\"wrist_l\": \"LeftWrist\", …}\n"
                   "  motionfusion simulate-imu clip.amc --sensors tautges2011 --rest-before 2 --noise 1 -o imu.h5   "
                   "# test input",
    "evaluate-motion": "motionfusion evaluate-motion rec.bvh --truth clip.amc --asf HDM_bd.asf --format json\n"
                       "  motionfusion evaluate-motion rec.bvh --truth clip.amc --asf HDM_bd.asf --preview cmp.gif\n"
                       "  motionfusion evaluate-motion rec.h5 --truth omc_motion.tsv --marker-map map.json\n"
                       "  motionfusion evaluate-motion rec.bvh --truth imu.h5   # simulate-imu's .h5 holds its motion "
                       "(with any --rest-before)",
}


def _motion_inputs(items, label_column, actor_column):
    """Motions from a clip CSV or from motion files / globs; with file/label/actor per clip."""
    import glob

    from ..io.formats import load_clip, load_motion

    if len(items) == 1 and items[0].lower().endswith(".csv"):
        from ..retrieval.database import read_clip_list

        import csv

        from ..errors import FormatError

        if not Path(items[0]).is_file():
            raise UserError(f"{items[0]}: no such clip list")
        try:
            with open(items[0], newline="") as fh:
                head = next(csv.reader(fh), [])
        except UnicodeDecodeError:
            raise FormatError(items[0], "not a text file; expected a clip list (CSV with a 'file' column)") from None
        if not head:
            raise FormatError(items[0], "empty; expected a clip list (CSV with a 'file' column)", 1)
        col = label_column or ("file" if "file" in head else head[0])
        rows = read_clip_list(items[0], col)
        if actor_column and actor_column not in rows[0]:
            raise UserError(f"{items[0]}: no column {actor_column!r} (columns: {', '.join(rows[0])})")
        info = [{"file": r["file"], "label": r.get(label_column, "") if label_column else "",
                 "actor": r.get(actor_column, "") if actor_column else "", "path": r.get("path", r["file"])}
                for r in rows]
        return (load_clip(r) for r in rows), info, len(rows)
    for opt, val in (("--label-column", label_column), ("--actor-column", actor_column)):
        if val:
            raise UserError(f"{opt} reads a column of a clip list (CSV); the inputs here are motion files")
    files = []
    for it in items:
        hits = sorted(glob.glob(it))
        if not hits and glob.has_magic(it):
            raise UserError(f"{it}: no file matches this pattern")
        files += hits if hits else [it]
    uniq = list({str(Path(f).resolve()): f for f in reversed(files)}.values())[::-1]  # first mention kept
    if len(uniq) < len(files):
        log(f"warning: {len(files) - len(uniq)} file(s) named more than once (overlapping patterns?); each is used once")
        files = uniq
    info = [{"file": f, "label": "", "actor": "", "path": f} for f in files]
    return (load_motion(f) for f in files), info, len(files)


class _logged_warnings:
    """Collect Python warnings while a progress bar runs and log each distinct one afterwards."""

    def __enter__(self):
        import warnings

        self._ctx = warnings.catch_warnings(record=True)
        self._caught = self._ctx.__enter__()
        warnings.simplefilter("always")
        return self

    def __exit__(self, *exc):
        self._ctx.__exit__(*exc)
        for msg in dict.fromkeys(str(w.message) for w in self._caught):
            log(f"warning: {msg}")
        return False


def _not_an_input(outputs, inputs) -> None:
    """An output that names one of the inputs is refused, --force or not (the input would be gone)."""
    ins = {Path(str(i)).resolve(): str(i) for i in inputs if i}
    for o in outputs:
        if o and Path(str(o)).resolve() in ins:
            raise UserError(f"{o}: this output is also an input ({ins[Path(str(o)).resolve()]}); name another file "
                            "(--force does not replace inputs)")


def _layout_names() -> list[str]:
    """The named sensor layouts: the reconstruction's and the ``sensors.layouts`` presets."""
    from ..reconstruction.knowledge import LAYOUTS
    from ..sensors.layouts import PRESETS

    return list(dict.fromkeys([*LAYOUTS, *PRESETS]))


def _is_layout(name) -> bool:
    """``name`` is a named sensor layout or a layout JSON file."""
    return name in _layout_names() or Path(name).is_file()


def _check_layouts(text):
    """The ``--layouts`` names, each a reconstruction layout, a ``sensors.layouts`` preset or a JSON file."""
    layouts = [s.strip() for s in text.split(",") if s.strip()]
    if not layouts:
        raise UserError(f"--layouts: expected one or more sensor layouts ({', '.join(_layout_names())} "
                        "or LAYOUT.json), got none")
    for lay in layouts:
        if not _is_layout(lay):
            raise UserError(f"--layouts: unknown sensor layout {lay!r}; expected one of "
                            f"{', '.join(_layout_names())} or a layout JSON file")
    if len(set(layouts)) != len(layouts):
        raise UserError(f"--layouts: {text!r} names a layout twice")
    return layouts


#: a knowledge base shorter than this many seconds cannot explain much motion (a warning, not an error)
_KB_MIN_SECONDS = 2.0


def cmd_kb(a) -> int:
    from ..reconstruction.knowledge import DEFAULT_WINDOW, KnowledgeBase

    if a.kb_verb != "build":
        raise UserError(f"kb: unknown action {a.kb_verb!r}; expected 'build'")
    if not a.inputs:
        raise UserError("kb build: give a clip list (CSV) or motion files")
    if not a.output:
        raise UserError("kb build: -o KB.h5 is required")
    from ..errors import check_positive

    check_positive("--kb-rate", a.kb_rate)
    check_positive("--smooth-hz", a.smooth_hz, allow_zero=True)
    layouts = _check_layouts(a.layouts)
    if abs(a.kb_rate - 60.0) > 1e-9:
        w = ", ".join(f"{1e3 * f / a.kb_rate:.0f}" for f in DEFAULT_WINDOW)
        log(f"note: the reconstruction's defaults were chosen at 60 Hz; the feature window of "
            f"{'/'.join(map(str, DEFAULT_WINDOW))} frames spans {w} ms at --kb-rate {a.kb_rate:g} (0, 50, 100 ms at 60)")
    from ..io.atomic import check_new, check_suffix

    check_suffix(a.output, (".h5", ".hdf5"), "the knowledge base (HDF5)")
    check_new([a.output], force=a.force)
    from ..progress import track

    with _logged_warnings():  # readers' and the retargeting's warnings, after the progress bars
        motions, info, n = _motion_inputs(a.inputs, a.label_column, a.actor_column)
        _not_an_input([a.output], list(a.inputs) + [c["path"] for c in info])
        motions = list(track(motions, progress=True, total=n, desc="reading clips"))
        kb = KnowledgeBase.from_motions(motions, layouts=layouts, rate=a.kb_rate,
                                        smooth_hz=None if a.smooth_hz <= 0 else a.smooth_hz, clips=info,
                                        progress=True)
    ref = motions[0].skeleton
    others = sum(m.skeleton is not ref and m.skeleton.names != ref.names for m in motions)
    if others:
        log(f"note: the poses are stored on the skeleton of {Path(str(info[0]['file'])).name}; {others} clip(s) on "
            "other rigs were retargeted onto it by body part")
    short = [Path(str(c.get("file", ""))).name for c, s0, s1 in zip(kb.clips, kb.starts, kb.stops)
             if s1 - s0 <= max(DEFAULT_WINDOW)]
    if short:
        log(f"warning: {len(short)} clip(s) are at most {max(DEFAULT_WINDOW) + 1} frames at {kb.rate:g} Hz, shorter than "
            f"the feature window, so their first frames repeat: {', '.join(short[:5])}{' …' if len(short) > 5 else ''}")
    seconds = kb.n_frames / kb.rate
    if seconds < _KB_MIN_SECONDS:
        log(f"warning: the knowledge base holds only {seconds:.2f} s of motion ({kb.n_frames} frames); a reconstruction "
            "can only repeat these poses — add clips (the 110 HDM05 clips of ../shared/data hold ~4 min)")
    kb.save(a.output, force=a.force, sources=a.inputs)
    log(f"wrote {a.output}: {len(kb.clips)} clips, {kb.n_frames} frames ({seconds:.1f} s) at {kb.rate:g} Hz")
    rows = [{"layout": lay, "sensors": ",".join(kb.sensors[lay]), "features": ",".join(fs),
             "dims": ",".join(str(v.shape[1]) for v in fs.values()), "clips": len(kb.clips), "frames": kb.n_frames,
             "rate_hz": kb.rate} for lay, fs in kb.features.items()]
    print_table(rows, a.format)
    return 0


def _read_stream(path, units):
    from ..io.bids import bids_paths, is_bids_motion, parse_units, read_bids_imu
    from ..io.formats import load_imu

    name = Path(path).name
    if name.endswith(("_motion.tsv", "_motion.tsv.gz", "_channels.tsv", "_motion.json")) and not is_bids_motion(path):
        chan = bids_paths(path)[1]
        raise UserError(f"{path}: a BIDS motion file needs its channels file beside it, and {chan} does not exist")
    if units:
        extra = sorted(set(parse_units(units)) - {"ACC", "ANGVEL", "MAGN", "ORNT"})
        if extra:
            raise UserError(f"--units {units}: reconstruct reads IMU channels (ACC, ANGVEL, MAGN, ORNT), not "
                            f"{', '.join(extra)}")
    if is_bids_motion(path):
        with _logged_warnings():
            return read_bids_imu(path, units=units)
    if units:
        raise UserError("--units applies to BIDS motion files only")
    return load_imu(path)


def _read_json(path, option):
    """A JSON option file: one line naming the option and file when it is missing or not JSON."""
    from ..errors import FormatError

    p = Path(path)
    if not p.is_file():
        raise UserError(f"{option} {path}: no such file")
    try:
        return json.loads(p.read_text())
    except json.JSONDecodeError as e:
        raise FormatError(p, f"not JSON ({e.msg}); {option} expects a JSON object", e.lineno) from None
    except UnicodeDecodeError:
        raise FormatError(p, f"not a text file; {option} expects a JSON object") from None


def _sensor_map(path, layout, layout_sensors):
    """``--sensor-map``: {layout sensor: stream sensor}, keys checked against the layout."""
    from ..errors import FormatError

    doc = _read_json(path, "--sensor-map")
    if not isinstance(doc, dict) or not all(isinstance(k, str) and isinstance(v, str) for k, v in doc.items()):
        raise FormatError(path, 'expected a JSON object {"LAYOUT SENSOR": "STREAM SENSOR", …} of names, e.g. '
                                f'{{"{layout_sensors[0]}": "leftWrist"}}')
    unknown = [k for k in doc if k not in layout_sensors]
    if unknown:
        raise UserError(f"--sensor-map {path}: {unknown[0]!r} is not a sensor of layout {layout!r}; its keys are "
                        f"the layout's sensors ({', '.join(layout_sensors)}), its values the file's")
    return doc


def _matched_sensors(stream, path, layout_sensors, sensor_map):
    """The stream sensor standing for each layout sensor (one line naming the file when one is missing
    or stands for two)."""
    from ..errors import ParameterError
    from ..reconstruction.online import match_stream_sensors

    try:
        return match_stream_sensors(stream.names, layout_sensors, sensor_map=sensor_map)
    except ParameterError as e:  # UnknownNameError is one
        raise UserError(f"{path}: {e.args[0] if e.args else e}") from None


#: stream fields each control feature reads
_FEATURE_FIELDS = {"a": ("acc",), "ahat": ("acc",), "ghat": ("acc", "q"), "orientation": ("q",)}


def _fill_leading_gaps(stream, path, feature):
    """Check the fields ``feature`` reads for NaN: a sensor without any sample is an error; samples
    before the first complete one take its values (the online rule holds a pose *forward*, so the
    first pose is held back to the start; warned); later gaps are counted (their poses repeat)."""
    from dataclasses import replace

    import numpy as np

    fields = [f for f in _FEATURE_FIELDS[feature] if getattr(stream, f) is not None]
    ok = np.ones(stream.n_samples, bool)
    for f in fields:
        fin = np.all(np.isfinite(getattr(stream, f)), axis=-1)  # (N, S)
        for j, name in enumerate(stream.names):
            if not fin[:, j].any():
                raise UserError(f"{path}: sensor {name!r} has no finite {f} sample (all NaN); --features {feature} "
                                "needs every layout sensor — map another one with --sensor-map")
        ok &= fin.all(axis=1)
    if not ok.any():
        raise UserError(f"{path}: no sample where all layout sensors ({', '.join(stream.names)}) have {'/'.join(fields)} "
                        "at once (their recordings do not overlap)")
    k0 = int(np.argmax(ok))
    if k0:
        log(f"warning: {path}: the first {k0} samples ({k0 / stream.rate:.2f} s) lack {'/'.join(fields)} of some "
            "sensor; they take the first complete sample's values (its pose is held back to the start)")
        kw = {}
        for f in fields:
            a = getattr(stream, f).copy()
            a[:k0] = a[k0]
            kw[f] = a
        stream = replace(stream, **kw)
    gaps = int((~ok[k0:]).sum())
    if gaps:
        log(f"warning: {path}: {gaps} later samples ({100 * gaps / stream.n_samples:.1f} %) have NaN; each repeats "
            "the previous pose (the reconstruction is online: nothing is interpolated)")
    return stream


def _units(stream) -> str:
    m = stream.meta
    used = m.get("units_used") or m.get("units_in_file")
    if used:
        return ",".join(f"{k}={v}" for k, v in used.items())
    return "SI (m/s², rad/s)" if m.get("format") not in ("bids-motion", "imu_csv") else "SI"


def cmd_reconstruct(a) -> int:
    import numpy as np

    from ..io.atomic import check_new, check_suffix
    from ..io.formats import MOTION_FORMATS, load_motion, save_motion
    from ..reconstruction.knowledge import KnowledgeBase
    from ..reconstruction.online import ReconstructionParams, reconstruct
    from ..sensors.orientation import METHODS

    orient_given = a.orient is not None
    a.orient = a.orient or "ours"
    if a.orient not in METHODS:
        raise UserError(f"--orient: unknown orientation filter {a.orient!r}; expected one of {', '.join(METHODS)}")
    check_suffix(a.output, tuple(MOTION_FORMATS), "the reconstructed motion")
    outputs = [a.output] + ([a.preview] if a.preview else [])
    amc = Path(a.output).suffix.lower() == ".amc"
    if amc:  # the AMC writer adds its ASF beside it
        outputs.append(str(Path(a.output).with_suffix(".asf")))
    check_new(outputs, force=a.force)
    _not_an_input(outputs, [a.imu_file, a.db, a.skeleton, a.sensor_map, a.asf])
    if a.preview:
        from ..viz.motion import check_video_path

        check_video_path(a.preview, force=a.force)
    kb = KnowledgeBase.load(a.db)
    layout = a.sensors
    if layout not in kb.features:
        if _is_layout(layout):
            raise UserError(f"{a.db}: no features for layout {layout!r} (has {', '.join(kb.features)}); "
                            f"rebuild with kb build --layouts {layout}")
        raise UserError(f"--sensors {layout}: not a layout of {a.db} (has {', '.join(kb.features)})")
    if a.features not in kb.features[layout]:
        alt = [lay for lay, fs in kb.features.items() if a.features in fs]
        raise UserError(f"--features {a.features}: layout {layout!r} has no {a.features!r} feature (has "
                        f"{', '.join(kb.features[layout])}"
                        + (f"; {a.db} has it for --sensors {alt[0]})" if alt else
                           "; it needs a layout with a pelvis sensor, e.g. kb build --layouts dip6)"))
    wanted = kb.sensors[layout]
    sensor_map = _sensor_map(a.sensor_map, layout, wanted) if a.sensor_map else None
    skeleton = None
    if a.asf and not a.skeleton:
        raise UserError("--asf names the skeleton of an AMC --skeleton; without --skeleton the output uses the "
                        "knowledge base's")
    if a.skeleton:
        if not Path(a.skeleton).exists():
            raise UserError(f"--skeleton {a.skeleton}: no such file")
        skeleton = load_motion(a.skeleton, asf=a.asf, bvh_unit=a.bvh_unit, bvh_up=a.bvh_up).skeleton
    if amc and (skeleton or kb.skeleton).meta.get("asf") is None:
        raise UserError(f"{a.output}: AMC needs an ASF skeleton and the output's is not one (a BVH rig); write "
                        ".bvh or .h5, or give --skeleton CLIP.amc --asf SKELETON.asf")
    stream = _read_stream(a.imu_file, a.units)
    if stream.n_samples == 0:
        raise UserError(f"{a.imu_file}: the stream has no samples")
    if orient_given and (stream.q is not None or a.features not in ("ghat", "orientation")):
        why = (f"--features {a.features} uses none" if a.features not in ("ghat", "orientation")
               else "the file has its own")
        raise UserError(f"--orient estimates orientations for --features ghat/orientation from a file without "
                        f"them; {why}")
    names = _matched_sensors(stream, a.imu_file, wanted, sensor_map)
    n_in, rate_in, units = stream.n_samples, stream.rate, _units(stream)
    if stream.acc is not None and np.isfinite(stream.acc).any():
        med = float(np.nanmedian(np.linalg.norm(stream.acc[:, [stream.names.index(n) for n in names]], axis=-1)))
        if not 4.0 < med < 25.0:  # gravity dominates a body-worn accelerometer's average reading
            log(f"warning: {a.imu_file}: the median |acc| of the layout's sensors is {med:.3g} m/s² (units read: "
                f"{units}); body-worn accelerometers read ~9.8 m/s² on average — are the units right? "
                f"(--units ACC=g|mg|m/s^2 for BIDS files)")
    unused = [n for n in stream.names if n not in names]
    if unused:
        more = [f"--sensors {lay} with {len(ss)}" for lay, ss in kb.sensors.items() if len(ss) > len(wanted)]
        log(f"note: layout {layout} uses {len(names)} of the file's {stream.n_sensors} sensors; not used: "
            f"{', '.join(unused[:8])}{' …' if len(unused) > 8 else ''}"
            + (f" ({a.db} also holds {', '.join(more)} sensors)" if more else ""))
    stream = stream.select(names) if names != stream.names else stream
    if a.mounting == "estimate":
        from ..reconstruction.alignment import align_to_knowledge_base

        if stream.acc is None:
            raise UserError(f"{a.imu_file}: --mounting estimate needs accelerations, and the file has none")
        stream, q_mount = align_to_knowledge_base(stream, kb, layout)
        if stream.q is not None and a.features in ("ghat", "orientation"):
            log("note: the file's orientations were turned by the estimated mountings as well")
        from .. import rotations as rot

        turned = {n: round(float(np.degrees(rot.angle(q))), 1) for n, q in zip(names, q_mount)}
        log("estimated sensor mountings (° turned onto the layout's axes): "
            + ", ".join(f"{n} {v:g}" for n, v in turned.items()))
    elif not stream.meta.get("simulated"):
        log(f"note: {Path(a.imu_file).name} is a recording: its sensors' axes are taken to follow the layout's "
            "(X along the bone, away from the body centre); --mounting estimate finds each sensor's mounting from "
            "the data")
    if a.features in ("ghat", "orientation") and stream.q is None:
        if stream.gyr is None:
            raise UserError(f"{a.imu_file}: --features {a.features} needs orientations, and the file has no "
                            "gyroscope to estimate them; use --features a or ahat")
        from ..sensors.orientation import orient_stream

        log(f"estimating orientations with the '{a.orient}' filter")
        stream = orient_stream(stream, method=a.orient)
    if abs(stream.rate - kb.rate) > 1e-9:
        if stream.rate < 0.9 * kb.rate:
            log(f"warning: {a.imu_file} is sampled at {stream.rate:g} Hz and is upsampled to the knowledge base's "
                f"{kb.rate:g} Hz (adds no detail); a knowledge base built with --kb-rate {stream.rate:g} matches it")
        stream = stream.resample(kb.rate)
    stream = _fill_leading_gaps(stream, a.imu_file, a.features)
    if kb.n_frames < a.k:
        log(f"warning: {a.db} holds {kb.n_frames} frames, fewer than --k {a.k}: every frame is a neighbour")
    params = ReconstructionParams.for_feature(a.features, k=a.k, graph=not a.no_graph, synthesis=a.synthesis,
                                              index=a.index)
    with _logged_warnings():
        res = reconstruct(stream, kb, layout=layout, feature=a.features, skeleton=skeleton, params=params,
                          sensor_map=dict(zip(wanted, names)), progress=True)
    save_motion(a.output, res.motion, force=a.force)
    log(f"wrote {a.output}")
    if a.preview:
        from ..viz.motion import save_motion_video

        save_motion_video(a.preview, res.motion, force=a.force, max_frames=a.preview_frames, progress=True)
        log(f"wrote {a.preview}")
    s = res.seconds
    row = {"input": Path(a.imu_file).name, "input_samples": n_in, "input_rate_hz": round(rate_in, 3),
           "units": units, "sensors": ",".join(f"{w}={n}" for w, n in zip(wanted, names)),
           "mounting": a.mounting,
           "frames": res.motion.n_frames, "rate_hz": res.motion.rate,
           "duration_s": round(res.motion.n_frames / res.motion.rate, 3), "layout": layout,
           "feature": a.features, "graph": not a.no_graph, "synthesis": a.synthesis,
           "held_samples": int(np.sum(res.path_length == 0)), "kb_frames": kb.n_frames,
           "fps": round(res.fps, 1),
           "latency_ms_mean": round(1e3 * float(s.mean()), 3),
           "latency_ms_p95": round(1e3 * float(np.percentile(s, 95)), 3),
           "lookahead_frames": 0, "median_path_length": float(np.median(res.path_length))}
    # one result: a field/value listing reads better than a 20-column line (csv/json keep the row)
    print_table(kv_rows(row) if a.format == "table" else [row], a.format)
    return 0


def _marker_map(path):
    """``--marker-map``: {joint or part[:tip]: marker | [markers]}, read and checked before the markers."""
    from ..errors import FormatError

    doc = _read_json(path, "--marker-map")
    example = '{"shank_l:tip": "lAnk", "forearm_l": ["lElbl", "lElbm"]}'
    if not isinstance(doc, dict) or not doc:
        raise FormatError(path, f"expected a non-empty JSON object {{joint or part[:tip]: marker | [markers]}}, "
                                f"e.g. {example}")
    for k, v in doc.items():
        ok = isinstance(v, str) or (isinstance(v, list) and v and all(isinstance(x, str) for x in v))
        if not ok:
            raise FormatError(path, f"{k!r}: expected a marker label or a list of labels, got {json.dumps(v)} "
                                    f"(e.g. {example})")
    return doc


def _check_marker_map_joints(jm, path, motion, motion_path):
    """Every key of the marker map names a bone or body part of the motion (``NAME`` or ``NAME:tip``)."""
    from ..bodyparts import PARTS, bone_for

    for key in jm:
        name, _, where = key.partition(":")
        if where not in ("", "tip"):
            raise UserError(f"--marker-map {path}: key {key!r}: expected NAME or NAME:tip (the bone's far end)")
        try:
            bone_for(motion.skeleton, name)
        except KeyError:
            raise UserError(f"--marker-map {path}: {name!r} is neither a bone of {motion_path} nor a body part "
                            f"({', '.join(PARTS)})") from None


def _compare_durations(pred, truth, motion_path, truth_path):
    """Warn when the two motions last differently (the metrics compare the shorter span only)."""
    d_m, d_t = pred.n_frames / pred.rate, truth.n_frames / truth.rate
    if abs(d_m - d_t) > max(2.0 / min(pred.rate, truth.rate), 0.02 * max(d_m, d_t)):
        hint = (" — a simulate-imu --rest-before stream starts with rest: compare with the motion stored in its "
                ".h5" if d_m > d_t else "")
        log(f"warning: {motion_path} lasts {d_m:.2f} s and {truth_path} {d_t:.2f} s; only the first "
            f"{min(d_m, d_t):.2f} s are compared{hint}")
    return d_m, d_t


def cmd_evaluate_motion(a) -> int:
    from ..evaluation.motion import marker_errors, motion_errors
    from ..io.formats import load_motion

    truth_path = a.truth
    low = truth_path.lower()
    markers = low.endswith(".c3d") or low.endswith(".tsv") or low.endswith(".json")
    if a.rate is not None:
        from ..errors import check_positive

        check_positive("--rate", a.rate)
    if not markers:  # options that only marker truth reads are refused, not silently ignored
        for opt, val in (("--marker-map", a.marker_map), ("--units", a.units),
                         ("--time-offset", a.time_offset or None)):
            if val is not None:
                raise UserError(f"{opt} applies to marker truth (C3D, BIDS *_motion.tsv); {truth_path} is a motion")
    if a.preview:  # checked before any work
        if markers:
            raise UserError(f"{truth_path}: --preview draws the motion against a true *motion*; marker truth "
                            "(C3D, BIDS) is not supported — drop --preview, or preview the motion alone with "
                            "'reconstruct --preview'")
        from ..viz.motion import check_video_path

        check_video_path(a.preview, force=a.force)
    if markers:
        if not a.marker_map:
            raise UserError(f"{truth_path}: a marker file needs --marker-map MAP.json ({{\"joint\": \"MARKER\" | [...]}})")
        jm = _marker_map(a.marker_map)
    # --bvh-unit/--bvh-up describe the truth; the motion is read as reconstruct writes it (cm, y up)
    # unless --motion-bvh-unit says otherwise — one unit for both scaled one of them wrongly
    pred = load_motion(a.motion, bvh_unit=a.motion_bvh_unit, bvh_up=a.motion_bvh_up)
    if markers:
        _check_marker_map_joints(jm, a.marker_map, pred, a.motion)
        if low.endswith(".c3d"):
            from ..io.c3d import read_c3d

            mk = read_c3d(truth_path)
        else:
            from ..io.bids import read_bids_markers

            with _logged_warnings():
                mk = read_bids_markers(truth_path, units=a.units)
        out = marker_errors(pred, mk, jm, time_offset=a.time_offset)
        if out["frames"] < 0.9 * pred.n_frames:
            log(f"warning: only {out['frames']} of the motion's {pred.n_frames} frames fall within the markers' "
                f"{mk.n_frames / mk.rate:.2f} s (after --time-offset {a.time_offset:g} s)")
        out["motion_frames"] = pred.n_frames
    else:
        truth = load_motion(truth_path, asf=a.asf, rate=a.rate, bvh_unit=a.bvh_unit, bvh_up=a.bvh_up)
        d_m, d_t = _compare_durations(pred, truth, a.motion, truth_path)
        out = motion_errors(pred, truth)
        out.update(motion_s=round(d_m, 3), truth_s=round(d_t, 3), rate_hz=round(pred.rate, 3))
        if a.preview:
            from ..viz.motion import save_motion_video

            save_motion_video(a.preview, pred, truth=truth, force=a.force, max_frames=a.preview_frames,
                              align=a.preview_align, labels=(f"motion ({Path(a.motion).name})",
                                                             f"truth ({Path(truth_path).name})"), progress=True)
            log(f"wrote {a.preview}")
    if a.format == "json":
        print(json.dumps(out))
    else:
        flat = {k: (json.dumps(v) if isinstance(v, dict) else v) for k, v in out.items()}
        print_table(kv_rows(flat) if a.format == "table" else [flat], a.format)  # one result: field/value
    return 0


def register(sub, verb) -> None:
    sp = verb("kb", "Knowledge base for reconstruction: every frame's pose and its virtual sensors' features",
              cmd_kb)
    sp.add_argument("kb_verb", metavar="action", choices=["build"], help="build: from a clip list (CSV) or motion files")
    sp.add_argument("inputs", nargs="*", help="clip list CSV (file column) or motion files / globs (AMC, BVH, h5)")
    sp.add_argument("-o", "--output", help="knowledge base (.h5)")
    sp.add_argument("--layouts", default="tautges2011,dip6",
                    help="sensor layouts, comma-separated (tautges2011, dip6, thesis-ch6, LAYOUT.json)")
    sp.add_argument("--kb-rate", type=float, default=60.0, help="rate of poses and features in Hz (default 60)")
    sp.add_argument("--smooth-hz", type=float, default=10.0, help="low-pass before differencing (0: none)")
    sp.add_argument("--label-column", help="clip list: column with a label to keep per clip")
    sp.add_argument("--actor-column", help="clip list: column with the actor (for leave-one-actor-out)")
    sp.add_argument("--force", action="store_true", help="overwrite the output")

    sp = verb("reconstruct", "Full-body motion from a few body-worn sensors, online (Tautges et al. 2011)",
              cmd_reconstruct)
    sp.add_argument("imu_file", help="IMU stream: .h5 (/imu), BIDS *_motion.tsv, IMU CSV, qmt .mat")
    sp.add_argument("--db", required=True, help="knowledge base from 'kb build'")
    sp.add_argument("--sensors", default="tautges2011", help="layout stored in the knowledge base "
                    "(tautges2011: 4 accelerometers at wrists and ankles; dip6: the 6 IMUs of DIP/TransPose/PIP)")
    sp.add_argument("--features", default="a", choices=["a", "ahat", "ghat", "orientation"],
                    help="control feature (a: Tautges's accelerations; ahat/ghat: ch. 3; orientation: 6 IMUs)")
    sp.add_argument("-o", "--output", required=True, help="output motion (.bvh, .h5)")
    sp.add_argument("--preview", help="stick-figure video of the result (.gif; .mp4 with the [viewer] extra), "
                    "or .png: a strip of skeleton frames")
    sp.add_argument("--preview-frames", type=count_arg, default=600,
                    help="at most this many video frames (default 600; a longer clip is decimated, the video "
                    "still lasts as long as the motion)")
    sp.add_argument("--skeleton", help="motion file whose skeleton the output uses (default: the knowledge base's)")
    sp.add_argument("--asf", help="ASF of an AMC --skeleton")
    sp.add_argument("--bvh-unit", type=float, default=0.01, help="metres per BVH unit of a BVH --skeleton "
                    "(default 0.01; a BVH output is always written in cm, y up)")
    sp.add_argument("--bvh-up", choices=("y", "z"), default="y", help="up axis of a BVH --skeleton")
    sp.add_argument("--sensor-map", help="JSON {layout sensor: stream sensor} where names do not match")
    sp.add_argument("--units", help="BIDS input: units per channel type overriding metadata and detection, "
                    "e.g. ACC=g")
    sp.add_argument("--mounting", choices=("layout", "estimate"), default="layout",
                    help="sensor axes: layout = as the layout's (simulated or calibrated streams; default), "
                    "estimate = each real sensor's mounting found from the data (gravity direction, then the "
                    "twist whose samples lie closest to the knowledge base's)")
    sp.add_argument("--orient", default=None, help="orientation filter for ghat/orientation when the file has "
                    "no orientations (ours, vqf, vqf_offline, fusion, madgwick; default ours)")
    sp.add_argument("--k", type=count_arg, default=64, help="neighbours per sample (default 64)")
    sp.add_argument("--no-graph", action="store_true", help="per-frame nearest neighbours (no neighbourhood graph)")
    sp.add_argument("--synthesis", default="gn", choices=["nn", "average", "gn"])
    sp.add_argument("--index", default="brute", choices=["kdtree", "pykdtree", "brute"], help="nearest-neighbour search")
    sp.add_argument("--force", action="store_true", help="overwrite outputs")

    sp = verb("evaluate-motion", "Errors of a reconstructed motion (joint position, SIP, angular, jitter)",
              cmd_evaluate_motion)
    sp.add_argument("motion", help="reconstructed motion (.bvh, .h5, .amc)")
    sp.add_argument("--truth", required=True, help="true motion (AMC/BVH/h5) or markers (C3D, BIDS)")
    sp.add_argument("--asf", help="ASF of an AMC truth")
    sp.add_argument("--rate", type=float, help="rate of an AMC truth in Hz")
    sp.add_argument("--bvh-unit", type=float, default=0.01, help="metres per BVH unit of a BVH truth (default 0.01)")
    sp.add_argument("--bvh-up", choices=("y", "z"), default="y", help="up axis of a BVH truth (default y)")
    sp.add_argument("--motion-bvh-unit", type=float, default=0.01,
                    help="metres per BVH unit of a BVH motion (default 0.01: what reconstruct writes)")
    sp.add_argument("--motion-bvh-up", choices=("y", "z"), default="y", help="up axis of a BVH motion (default y)")
    sp.add_argument("--marker-map", help="JSON {joint or part[:tip]: marker | [markers]} for marker truth")
    sp.add_argument("--time-offset", type=float, default=0.0, help="seconds added to the motion's times for markers")
    sp.add_argument("--units", help="BIDS marker truth: unit override, e.g. POS=mm")
    sp.add_argument("--preview", help="video of the motion (blue) and a true motion (orange), .gif/.mp4, or a "
                    ".png strip of frames; the truth is resampled to the motion's rate (not for marker truth)")
    sp.add_argument("--preview-align", choices=("start", "frame", "none"), default="start",
                    help="place the truth in the preview: start = turned about z and shifted once onto the "
                    "motion's first frame (drift shows; default), frame = fitted every frame (pose only, as "
                    "the errors), none = as recorded")
    sp.add_argument("--preview-frames", type=count_arg, default=600, help="at most this many video frames (default 600)")
    sp.add_argument("--force", action="store_true", help="overwrite the preview")
