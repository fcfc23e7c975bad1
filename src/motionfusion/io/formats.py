"""One entry point per job over all formats: load a motion, save a motion, describe a file.

Formats are chosen by extension (``.gz`` allowed for text formats): ``.asf`` skeleton,
``.amc`` motion (needs its ASF: given, or found next to it), ``.bvh``, ``.c3d`` markers,
``.h5``/``.hdf5`` the project's container.
"""
from __future__ import annotations

import re
from pathlib import Path

import numpy as np

from ..errors import FormatError, check_positive
from ..motion import Motion
from ..sensors.imu import ImuStream
from . import asf_amc, bvh, c3d, hdf5
from ._text import fmt_suffix, stem

MOTION_FORMATS = (".amc", ".bvh", ".h5", ".hdf5")


def guess_asf(amc_path) -> Path | None:
    """The ASF that belongs to an AMC: ``HDM_bd_…amc`` → ``HDM_bd.asf``, ``13_29.amc`` → ``13.asf``.

    Looks in the AMC's folder, its parent, and ``asf/`` folders next to those; a folder holding
    exactly one ASF also counts.
    """
    p = Path(amc_path)
    s = stem(p)
    m = re.match(r"^(HDM_[a-z]+)_", s)
    keys = [m.group(1)] if m else []
    m2 = re.match(r"^(\d+)_\d+", s)
    if m2:
        keys.append(m2.group(1))
    dirs = []
    for d in (p.parent, p.parent.parent, p.parent.parent.parent):
        dirs += [d, d / "asf"]
    for d in dirs:
        for k in keys:
            for ext in (".asf", ".ASF", ".asf.gz"):
                if (d / (k + ext)).is_file():
                    return d / (k + ext)
    for d in dirs[:2]:
        found = sorted(d.glob("*.asf")) if d.is_dir() else []
        if len(found) == 1:
            return found[0]
    return None


def rate_from_name(path, default: float = 120.0) -> float:
    """HDM05 names end in take and frame rate (``HDM_bd_squat1Reps_001_120.amc``); anything else
    (CMU ``13_29.amc`` — there the number is the trial) gets ``default`` (CMU and HDM05: 120 Hz)."""
    m = re.match(r"^HDM_.+_\d+_(\d{2,4})$", stem(path))
    if m and 10 <= int(m.group(1)) <= 2000:
        return float(m.group(1))
    return default


def load_motion(path, asf=None, rate: float | None = None, bvh_unit: float = 0.01, bvh_up: str = "y") -> Motion:
    """Read a motion from AMC (+ASF), BVH or the HDF5 container.

    ``rate`` (Hz, AMC only; default from the name) and ``bvh_unit`` (metres per BVH unit) must
    be finite and positive (:class:`ParameterError` otherwise, also for formats not using them).
    """
    if rate is not None:
        check_positive("rate (Hz, --rate)", rate)
    check_positive("bvh_unit (metres per BVH length unit, --bvh-unit)", bvh_unit)
    path = Path(path)
    if not path.exists():
        raise FormatError(path, "no such file")
    ext = fmt_suffix(path)
    if ext == ".amc":
        asf = asf or guess_asf(path)
        if asf is None:
            raise FormatError(path, "AMC needs its skeleton: pass --asf SKELETON.asf (none found next to the file)")
        return asf_amc.read_amc(path, asf_amc.read_asf(asf), rate=rate_from_name(path) if rate is None else rate)
    if ext == ".bvh":
        return bvh.read_bvh(path, unit=bvh_unit, up=bvh_up)
    if ext in (".h5", ".hdf5"):
        return hdf5.read_motion_h5(path)
    raise FormatError(path, f"unknown motion format {ext or '(no extension)'!r}; expected one of "
                            f"{', '.join(MOTION_FORMATS)}")


def load_imu(path) -> ImuStream:
    """Read a raw IMU log of any supported format.

    ``.hdf5``/``.h5``: a BROAD trial or a motionfusion container with an ``imu`` group;
    ``.csv``/``.csv.gz``: :mod:`motionfusion.io.imu_csv`; ``.mat``: the qmt full-body file.
    The stream's ``t`` holds the log's time stamps where it has them (CSV), else ``None``.
    """
    path = Path(path)
    suf = fmt_suffix(path)
    if suf in (".hdf5", ".h5"):
        from .broad import is_broad, read_broad

        if is_broad(path):
            return read_broad(path).stream
        return hdf5.read_imu_h5(path)
    if suf == ".csv":
        from .imu_csv import read_imu_csv

        return read_imu_csv(path)[0]
    if suf == ".mat":
        from .qmt_mat import read_qmt_mat

        return read_qmt_mat(path)
    raise FormatError(path, f"unknown IMU file type {suf or '(none)'!r} (use .hdf5/.h5, .csv or .mat)")


def _actor_key(amc_path) -> str | None:
    """The skeleton an AMC's name implies: ``HDM_bd_…`` → ``HDM_bd``, ``13_29`` → ``13``."""
    s = stem(amc_path)
    m = re.match(r"^(HDM_[a-z]+)_", s) or re.match(r"^(\d+)_\d+$", s)
    return m.group(1) if m else None


def foreign_skeleton_warnings(rows) -> list[str]:
    """Clip-list rows whose ASF looks like another actor's (an AMC carries no bone lengths, so
    a wrong ASF would be read silently with the wrong proportions). Two checks:

    * the actor in the AMC's name (``HDM_bk_…`` / ``13_29``) against an ASF named in the same
      scheme (``HDM_bd.asf`` / ``86.asf``);
    * the skeleton each AMC names in its ``#!OML:ASF`` header line: rows sharing one ASF whose
      headers name different skeletons (``Bastian.ASF`` and ``bjorn.ASF``) mix actors.

    Returns one message per finding (empty when all is consistent).
    """
    out = []
    by_asf: dict[str, dict[str, list[str]]] = {}
    for r in rows:
        amc, asf = r.get("path"), r.get("asf_path")
        if not amc or not asf or fmt_suffix(amc) != ".amc":
            continue
        key, asf_key = _actor_key(amc), stem(asf)
        if key and re.match(r"^(HDM_[a-z]+|\d+)$", asf_key) and asf_key.lower() != key.lower():
            out.append(f"{amc}: the clip list gives skeleton {Path(asf).name}, but the file name says actor "
                       f"{key!r} ({key}.asf); an AMC has no bone lengths, so it would move with the wrong proportions")
        oml = asf_amc.amc_header_asf(amc)
        if oml:
            by_asf.setdefault(str(asf), {}).setdefault(oml.lower(), []).append(str(amc))
    for asf, groups in by_asf.items():
        if len(groups) < 2:
            continue
        major = max(groups, key=lambda g: len(groups[g]))
        for g, files in groups.items():
            if g != major:
                out.append(f"{len(files)} clip(s) listed with {Path(asf).name} name another skeleton in their "
                           f"'#!OML:ASF' line ({g}, the other {len(groups[major])}: {major}), e.g. {files[0]}")
    return out


def load_clip(row: dict, rate: float | None = None) -> Motion:
    """The clip of a clip-list row (as from ``retrieval.database.read_clip_list``): ``path``,
    optional ``asf_path``, optional ``rate`` (or ``fps``) column in Hz, and an optional 1-based inclusive frame range
    ``start_frame_1based``/``end_frame_1based`` (as in the CMU ``segments.csv``)."""
    col = row.get("rate") or row.get("fps")
    if rate is None and col:
        rate = check_positive(f"clip list rate column of {row['path']}", col)
    m = load_motion(row["path"], asf=row.get("asf_path"), rate=rate)
    s = row.get("start_frame_1based") or row.get("start_frame")
    e = row.get("end_frame_1based") or row.get("end_frame")
    if s and e:
        m = m[int(s) - 1:int(e)]
    return m


IMU_FORMATS = (".h5", ".hdf5", ".csv")


def imu_output_format(path) -> str:
    """``"h5"`` or ``"csv"`` for an IMU output path by its extension; :class:`FormatError` for any other
    (a ``-o sim.png`` would otherwise get HDF5 under a name no reader accepts). Check it before the work."""
    ext = fmt_suffix(path)
    if ext in (".h5", ".hdf5"):
        return "h5"
    if ext == ".csv":
        return "csv"
    raise FormatError(path, f"unknown output format {ext or '(no extension)'!r} for IMU streams; expected one of "
                            f"{', '.join(IMU_FORMATS)} (.csv: the layout of motionfusion.io.imu_csv, one column group "
                            "per sensor)")


def save_imu(path, stream: ImuStream, *, motion: Motion | None = None, force: bool = False, sources=(),
             fmt: str | None = None) -> Path:
    """Write an IMU stream by extension: the HDF5 container (with ``motion`` if given) or CSV in the
    :mod:`motionfusion.io.imu_csv` layout (every sensor, ``name/`` prefixes; the motion is not
    stored). ``fmt`` (``"h5"``/``"csv"``) overrides the extension, e.g. for a temporary path."""
    fmt = fmt or imu_output_format(path)
    if fmt == "csv":
        from .imu_csv import write_imu_csv

        write_imu_csv(path, stream, t=stream.t, sensor=None, force=force)
    else:
        hdf5.write_h5(path, motion=motion, imu=stream, force=force, sources=list(sources))
    return Path(path)


def save_motion(path, motion: Motion, force: bool = False, target_asf=None, bvh_unit: float = 0.01,
                bvh_up: str = "y") -> list[Path]:
    """Write a motion; returns the files written (AMC output may add its ASF)."""
    path = Path(path)
    ext = fmt_suffix(path)
    if ext == ".amc":
        written = []
        if target_asf is not None:
            motion = motion.retarget(asf_amc.read_asf(target_asf))
        elif motion.skeleton.meta.get("asf") is None:
            raise FormatError(path, "writing AMC from a non-ASF skeleton needs --target-asf SKELETON.asf "
                                    "(joint rotations are copied by bone name)")
        else:
            asf_out = path.with_name(stem(path) + ".asf")
            asf_amc.write_asf(asf_out, motion.skeleton, force=force)
            written.append(asf_out)
        asf_amc.write_amc(path, motion, force=force)
        return written + [path]
    if ext == ".bvh":
        bvh.write_bvh(path, motion, unit=bvh_unit, up=bvh_up, force=force)
        return [path]
    if ext in (".h5", ".hdf5"):
        hdf5.write_h5(path, motion=motion, force=force, sources=[motion.meta.get("source", "")])
        return [path]
    raise FormatError(path, f"unknown output format {ext or '(no extension)'!r}; expected one of "
                            f"{', '.join(MOTION_FORMATS)}")


def describe(path, asf=None, *, camera=None, size=None, depth_scale: float = 1000.0, c3d_up: str = "z") -> dict:
    """What a file holds: kind, frames, rate, duration, units — for ``motionfusion info``.

    Depth inputs (a folder or glob of frames, ``.png``/``.u16``/``.raw``/``.npy``) and point clouds
    (``.ply``/``.obj``) are described by :func:`motionfusion.io.depth.describe_depth` (``camera``,
    ``size``, ``depth_scale`` as for :func:`~motionfusion.io.depth.read_depth`).
    """
    from . import depth as _depth

    if _depth.is_depth_input(path) or fmt_suffix(path) in (".ply", ".obj"):
        fmt = "folder" if Path(path).is_dir() else (fmt_suffix(path).lstrip(".") or "glob")
        return {"file": str(path), "format": fmt,
                **_depth.describe_depth(path, camera=camera, size=size, depth_scale=depth_scale)}
    path = Path(path)
    if not path.exists():
        raise FormatError(path, "no such file")
    ext = fmt_suffix(path)
    info: dict = {"file": str(path), "format": ext.lstrip(".")}
    if ext == ".asf":
        sk = asf_amc.read_asf(path)
        info.update(kind="skeleton", bones=sk.n_bones, channels=sk.n_channels, units="m, rad (file: "
                    f"{sk.meta['asf']['unit_m'] * 1000:.3f} mm per unit, angles {sk.meta['asf']['units'].get('angle')})",
                    height_m=round(float(np.ptp(sk.tip_positions(*sk.forward_kinematics(sk.zero_pose()))[0][:, 2])), 3))
        return info
    if ext == ".c3d":
        mk = c3d.read_c3d(path, up=c3d_up)
        info.update(kind="markers", markers=len(mk.labels), frames=mk.n_frames, rate_hz=mk.rate,
                    duration_s=round(mk.duration, 3), units=f"m (file: {mk.meta['units_in_file']})",
                    missing_samples=int(np.isnan(mk.positions[..., 0]).sum()),
                    labels=" ".join(lab.split(":")[-1] for lab in mk.labels),
                    lab_up_axis=mk.meta["up"], height_range_m=round(float(np.nanmax(mk.positions[..., 2])
                                                                          - np.nanmin(mk.positions[..., 2])), 3),
                    model_outputs_left_out=len(mk.meta.get("model_outputs", [])))
        return info
    if ext in (".h5", ".hdf5"):
        from .broad import is_broad

        if is_broad(path):
            from .broad import read_broad

            t = read_broad(path)
            info.update(kind="IMU trial (BROAD) with optical reference orientation", sensors=" ".join(t.stream.names),
                        samples=t.stream.n_samples, rate_hz=round(t.rate, 3), duration_s=round(t.stream.duration, 3),
                        fields=" ".join(t.stream.fields()), movement_fraction=round(float(t.movement.mean()), 3),
                        reference_nan_fraction=round(float(np.isnan(t.opt_quat[:, 0]).mean()), 3),
                        units="acc m/s^2, gyr rad/s, mag uT, reference q [wxyz] sensor -> ENU")
            return info
        d = hdf5.describe_h5(path)
        info["kind"] = "container: " + ", ".join(d["groups"])
        if "motion" in d:
            m = d["motion"]
            info.update(frames=m["frames"], rate_hz=m["rate"], duration_s=round(m["frames"] / m["rate"], 3),
                        bones=m["bones"], channels=m["channels"])
        if "imu" in d:
            u = d["imu"]
            # beside a motion (render --imu, simulate-imu -o x.h5 of a resampled motion) the IMU
            # keeps its own clock: its rate and duration get their own keys, not the motion's
            pre = "imu_" if "motion" in d else ""
            info.update({"sensors": " ".join(u["sensors"]), "samples": u["samples"], f"{pre}rate_hz": u["rate"],
                         f"{pre}duration_s": round(u["samples"] / u["rate"], 3)})
            info.update(fields=" ".join(u["fields"]),
                        frame=u["frame"], units="q [wxyz], acc m/s^2, gyr rad/s, mag uT, pos m")
        for name in ("database", "templates", "shape", "scan"):
            for k, v in d.get(name, {}).items():
                if v is None or v == "" or v == []:
                    continue
                info[f"{name}_{k}"] = " ".join(map(str, v)) if isinstance(v, list) else v
        if "depth" in d["groups"]:
            dd = _depth.describe_depth(path, camera=camera)
            info.update({k if k.startswith("depth") else f"depth_{k}": v for k, v in dd.items() if k != "kind"})
        return info
    if ext in (".amc", ".bvh"):
        m = load_motion(path, asf=asf)
        info.update(kind="motion (skeleton + poses)", frames=m.n_frames, rate_hz=m.rate,
                    duration_s=round(m.duration, 3), bones=m.skeleton.n_bones, channels=m.skeleton.n_channels,
                    units="m, rad (world z-up)")
        if ext == ".amc":
            info["skeleton"] = m.skeleton.meta.get("source")
        return info
    if ext in (".tsv", ".json"):
        from .bids import is_bids_motion, read_bids_motion

        if is_bids_motion(path):
            import warnings

            with warnings.catch_warnings(record=True) as caught:
                warnings.simplefilter("always")
                rec = read_bids_motion(path)
            info.update(kind="BIDS motion", rate_hz=round(rec.rate, 3), samples=rec.meta["samples"],
                        duration_s=round(rec.meta["samples"] / rec.rate, 3),
                        units_used=", ".join(f"{k} {v}" for k, v in rec.units.items()))
            if rec.imu is not None:
                info.update(sensors=" ".join(rec.imu.names), fields=" ".join(rec.imu.fields()))
            if rec.markers is not None:
                info.update(markers=len(rec.markers.labels))
            if caught:
                info["warnings"] = " | ".join(str(w.message) for w in caught)
            return info
    if ext in (".csv", ".mat"):
        s = load_imu(path)
        info.update(kind="IMU log", sensors=" ".join(s.names), samples=s.n_samples, rate_hz=round(s.rate, 3),
                    duration_s=round(s.duration, 3), fields=" ".join(s.fields()),
                    units="acc m/s^2, gyr rad/s, mag uT")
        return info
    raise FormatError(path, f"unknown file type {ext or '(no extension)'!r}; supported: .asf .amc .bvh .c3d .h5 "
                            ".hdf5 .csv .mat")
