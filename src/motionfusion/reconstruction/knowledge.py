"""The knowledge base of motion reconstruction (Tautges et al. 2011; thesis §3.5).

Every frame of every database motion contributes one entry: its pose (the channels of one
reference skeleton) and, per sensor layout, the control features its virtual sensors would
measure (:mod:`motionfusion.reconstruction.features`). At query time the features are indexed
in a k-d tree (``scipy.spatial.cKDTree``: the field's standard, and at 10⁴–10⁵ frames × ≤ 40
dimensions a K = 64 query takes ~0.1 ms, far below the frame budget) and the poses are expanded
into what synthesis needs — joint positions, velocities and accelerations in each frame's
heading frame — on the *output* skeleton (:meth:`KnowledgeBase.prepare`).

Layout inside the project's container (``io.hdf5``)::

    /knowledge_base        attrs: rate [Hz], smooth_hz, window (JSON frames), layouts (JSON:
                                  name → sensor entries), sources (JSON), format "kb-1"
        motion/            the poses of all clips on the reference skeleton (io.hdf5 motion group)
        clips/             file, label, actor (str), start, stop (frames of the pose array)
        features/<layout>/<feature>   (N, d) float32, per frame (the window is stacked at query time)
        features/<layout>  attrs: sensors (JSON names), root_forward (JSON 3-vector)

Sensor simulation follows the retrieval database (:func:`motionfusion.retrieval.database.clip_stream`):
virtual IMUs on each clip's own skeleton at the source rate, low-passed at ``smooth_hz`` before
differencing, resampled to the knowledge base's ``rate``; orientations are the exact mocap ones
(the query side uses the filter's estimates).

Examples
--------
>>> from motionfusion.datasets import bundled_motion
>>> m = bundled_motion("bd", "kickLFront1Reps")
>>> kb = KnowledgeBase.from_motions([m], layouts=("tautges2011",), rate=30.0)
>>> kb.n_frames == len(m.resample(30.0)), sorted(kb.features["tautges2011"])
(True, ['a', 'ahat', 'ghat'])
"""
from __future__ import annotations

import json
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from .. import rotations as rot
from ..errors import FormatError, ParameterError, UnknownNameError
from ..io import hdf5
from ..motion import Motion
from ..progress import track
from ..sensors.layouts import layout as resolve_layout
from ..sensors.virtual import simulate_imu
from .features import frame_features, heading_angle, root_sensor_index, yaw_quat

__all__ = ["KnowledgeBase", "Prepared", "LAYOUTS", "motion_root", "onto_skeleton", "layout_entries", "layout_features", "DEFAULT_RATE",
           "DEFAULT_WINDOW", "rest_forward", "simulate_layout"]

DEFAULT_RATE = 60.0  # Hz
DEFAULT_SMOOTH_HZ = 10.0
DEFAULT_WINDOW = (0, 3, 6)  # frames at 60 Hz: now, 50 ms and 100 ms ago

#: sensor layouts of the reconstruction (names → entries for :func:`motionfusion.sensors.layouts.layout`)
LAYOUTS = {
    "tautges2011": "tautges2011",  # accelerometers at both wrists and ankles
    "dip6": "dip6",  # DIP / TransPose / PIP: pelvis, forearms (near the wrist), lower legs, head
    "thesis-ch6": "thesis-ch6",
}


def layout_entries(name):
    """What :func:`~motionfusion.sensors.layouts.layout` takes for a layout name, preset or JSON file.

    Parameters
    ----------
    name : str or list
        A :data:`LAYOUTS` name, a ``sensors.layouts`` preset, a JSON file ``{"sensors": [...]}``
        or a list of entries.

    Returns
    -------
    entries : str or list
        A preset name or the list of sensor entries.

    Raises
    ------
    FormatError
        A JSON file without a ``sensors`` list.

    Examples
    --------
    >>> layout_entries("dip6"), layout_entries([{"name": "s", "bone": "head"}])
    ('dip6', [{'name': 's', 'bone': 'head'}])
    """
    if isinstance(name, (list, tuple)):
        return list(name)
    if name in LAYOUTS:
        return LAYOUTS[name]
    p = Path(name)
    if p.is_file():
        try:
            return json.loads(p.read_text())["sensors"]
        except (json.JSONDecodeError, KeyError, TypeError) as e:
            raise FormatError(p, f"expected JSON {{\"sensors\": [...]}} ({e})") from None
    return name  # a layouts.py preset, resolved (or rejected) there


def layout_features(names) -> list[str]:
    """Features a layout supports: the chapter-3 ones always, ``orientation`` with a root (pelvis) sensor.

    Parameters
    ----------
    names : sequence of str
        The layout's sensor names.

    Returns
    -------
    features : list of str

    Examples
    --------
    >>> layout_features(["wrist_l", "wrist_r"]), layout_features(["pelvis", "head"])[-1]
    (['a', 'ahat', 'ghat'], 'orientation')
    """
    from .features import ROOT_SENSOR_NAMES

    out = ["a", "ahat", "ghat"]
    if len(names) >= 2 and any(n.lower() in ROOT_SENSOR_NAMES for n in names):
        out.append("orientation")
    return out


def rest_forward(skeleton) -> np.ndarray:
    """World forward direction of the skeleton at rest (``left × up``, as the layouts use).

    Parameters
    ----------
    skeleton : Skeleton

    Returns
    -------
    forward : ndarray, shape (3,)
        Unit vector, horizontal.

    Examples
    --------
    >>> from motionfusion.datasets import bundled_motion
    >>> rest_forward(bundled_motion().skeleton).round(3).tolist()   # ASF skeletons face +x at rest
    [1.0, 0.0, 0.0]
    """
    from ..sensors.layouts import _forward, _rest_frame

    return _forward(skeleton, _rest_frame(skeleton)[1])


def simulate_layout(motion: Motion, layout_name, *, rate: float, smooth_hz=DEFAULT_SMOOTH_HZ, noise=None, rng=None,
                    estimate: str | None = None, lead_in: float = 0.0):
    """Virtual IMUs of ``layout_name`` on ``motion`` at ``rate`` (optionally noisy, orientations re-estimated).

    Parameters
    ----------
    motion : Motion
    layout_name : str or list
        A :data:`LAYOUTS` name, a ``sensors.layouts`` preset, a layout JSON file or entries.
    rate : float
        Output rate in Hz.
    smooth_hz : float or None
        Low-pass of the virtual sensors before differencing.
    noise : NoiseModel, optional
    rng : numpy.random.Generator, optional
    estimate : str, optional
        Re-estimate the orientations with this filter (``orient_stream``) from the (noisy) samples.
    lead_in : float
        Seconds of rest in the first pose *before* the motion: the sensors and the orientation
        filter run through it (as a recording starts with the subject standing still, which IMU
        systems ask for), and it is cut from the returned stream, whose sample 0 is the motion's
        frame 0. Without it a filter starts cold in the middle of the movement.

    Returns
    -------
    stream : ImuStream
        (N, S, 3) samples at ``rate``.
    specs : list of SensorSpec

    Examples
    --------
    >>> from motionfusion.datasets import bundled_motion
    >>> m = bundled_motion("bd", "kickLFront1Reps")
    >>> s, specs = simulate_layout(m, "dip6", rate=60.0, lead_in=1.0)
    >>> s.n_samples == len(m.resample(60.0)), [sp.name for sp in specs][:2]
    (True, ['pelvis', 'forearm_l'])
    """
    specs = resolve_layout(motion.skeleton, layout_entries(layout_name))
    src = motion.with_rest(lead_in) if lead_in else motion
    s = simulate_imu(src, specs, smooth_hz=smooth_hz, noise=noise, rng=rng)
    if estimate:
        from ..sensors.orientation import orient_stream

        s = orient_stream(s, method=estimate)
    if abs(s.rate - rate) > 1e-9:
        s = s.resample(rate)
    if lead_in:
        k = int(round(lead_in * motion.rate)) * rate / motion.rate
        k = int(round(k))
        s = s[k:]
        if s.t is not None:
            s = replace(s, t=s.t - s.t[0])
    return s, specs


def _root_forward_local(motion_skeleton, specs) -> np.ndarray:
    """The root sensor's rest forward direction in its own frame."""
    from ..sensors.layouts import _rest_frame

    q0, _ = _rest_frame(motion_skeleton)
    r = root_sensor_index([s.name for s in specs])
    qs = rot.multiply(q0[specs[r].bone], specs[r].rotation)
    return rot.rotate(rot.conjugate(qs), rest_forward(motion_skeleton))


def onto_skeleton(motion: Motion, skeleton) -> Motion:
    """The motion on ``skeleton``: its channels as they are where both rigs have the same channels
    and rest frames (the actors of one data set; BVH position channels stay intact), else
    :meth:`Motion.retarget`.

    Parameters
    ----------
    motion : Motion
    skeleton : Skeleton
        The target rig.

    Returns
    -------
    motion : Motion
        On ``skeleton`` (``motion`` itself when it is already on it).

    Examples
    --------
    >>> from motionfusion.datasets import bundled_motion
    >>> m, other = bundled_motion("bd"), bundled_motion("bk", "squat1Reps").skeleton
    >>> onto_skeleton(m, other).skeleton is other, bool((onto_skeleton(m, other).channels == m.channels).all())
    (True, True)
    """
    sk = motion.skeleton
    if skeleton is sk:
        return motion
    if sk.channel_names == skeleton.channel_names and np.allclose(sk.rest_rotations, skeleton.rest_rotations) \
            and np.allclose(sk.dof_axis, skeleton.dof_axis):
        return Motion(skeleton, motion.channels, motion.rate, motion.labels, motion.name, dict(motion.meta))
    return motion.retarget(skeleton)


def motion_root(skeleton) -> int:
    """The bone that carries the body's global motion: the pelvis where the rig has a static bone
    above it (Bandai Namco's ``joint_Root`` stays at the origin while ``Hips`` walks), else bone 0.

    Parameters
    ----------
    skeleton : Skeleton

    Returns
    -------
    bone : int

    Examples
    --------
    >>> from motionfusion.datasets import bundled_motion
    >>> motion_root(bundled_motion().skeleton)
    0
    """
    from ..bodyparts import bone_for

    try:
        b = bone_for(skeleton, "pelvis")
    except KeyError:
        return 0
    has_trans = any(skeleton.dof_kind[k] == 1 for k in skeleton.bone_dofs(b))
    return b if b != 0 and has_trans else 0


@dataclass
class KnowledgeBase:
    """Poses and per-layout control features of every database frame.

    Parameters
    ----------
    poses : Motion
        All clips concatenated on one reference skeleton, at ``rate``.
    starts, stops : (M,) int
        Frame range of each clip (stop exclusive).
    clips : list of dict
        ``file``, ``label``, ``actor`` of each clip.
    features : dict
        ``{layout: {feature: (N, d) float32}}``.
    sensors : dict
        ``{layout: [sensor names]}``.
    root_forward : dict
        ``{layout: (3,) root sensor's forward direction in its frame}``.
    layouts : dict
        ``{layout: entries}`` as resolved by ``sensors.layouts.layout``.
    rate, smooth_hz : float
    meta : dict
        Provenance (``source`` file after :meth:`load`).
    """

    poses: Motion
    starts: np.ndarray
    stops: np.ndarray
    clips: list
    features: dict
    sensors: dict
    root_forward: dict
    layouts: dict
    rate: float
    smooth_hz: float | None = DEFAULT_SMOOTH_HZ
    meta: dict = field(default_factory=dict)

    @property
    def n_frames(self) -> int:
        return self.poses.n_frames

    @property
    def skeleton(self):
        return self.poses.skeleton

    @property
    def clip_of(self) -> np.ndarray:
        out = np.empty(self.n_frames, dtype=np.int64)
        for i, (a, b) in enumerate(zip(self.starts, self.stops)):
            out[a:b] = i
        return out

    # ------------------------------------------------------------------ building
    @classmethod
    def from_motions(cls, motions, *, layouts=("tautges2011", "dip6"), rate: float = DEFAULT_RATE,
                     smooth_hz: float | None = DEFAULT_SMOOTH_HZ, clips=None, skeleton=None,
                     progress=False) -> "KnowledgeBase":
        """Build from motions (any skeletons with the reference skeleton's bone names).

        Parameters
        ----------
        motions : iterable of Motion
        layouts : sequence of layout names (:data:`LAYOUTS`, ``sensors.layouts`` presets or JSON files)
        rate : float
            Knowledge-base rate in Hz (poses and features).
        smooth_hz : float or None
            Low-pass before differencing (virtual sensors).
        clips : list of dict, optional
            ``file``/``label``/``actor`` per motion (default from the motion names).
        skeleton : Skeleton, optional
            Reference skeleton (default: the first motion's).

        Returns
        -------
        KnowledgeBase
        """
        motions = list(motions)
        if not motions:
            raise ParameterError("knowledge base: no motions")
        ref = skeleton or motions[0].skeleton
        chans, starts, stops, feats, sensors, fwd = [], [], [], {}, {}, {}
        info = list(clips) if clips is not None else [{"file": m.name, "label": "", "actor": ""} for m in motions]
        n = 0
        for m in track(motions, progress=progress, total=len(motions), desc="knowledge base"):
            if m.n_frames < 8:
                raise ParameterError(f"knowledge base: clip {m.name!r} has {m.n_frames} frames; need ≥ 8")
            pm = m.resample(rate) if abs(m.rate - rate) > 1e-9 else m
            per = {}
            L = pm.n_frames
            for lay in layouts:
                s, specs = simulate_layout(m, lay, rate=rate, smooth_hz=smooth_hz)
                L = min(L, s.n_samples)
                names = [sp.name for sp in specs]
                if lay in sensors and sensors[lay] != names:
                    raise ParameterError(f"layout {lay}: sensors differ between clips")
                sensors[lay] = names
                fwd.setdefault(lay, _root_forward_local(m.skeleton, specs))
                per[lay] = {f: frame_features(s, f, root_forward=fwd[lay])
                            for f in layout_features(names)}
            pm = onto_skeleton(pm, ref)
            chans.append(pm.channels[:L])
            for lay, fs in per.items():
                for f, a in fs.items():
                    feats.setdefault(lay, {}).setdefault(f, []).append(a[:L].astype(np.float32))
            starts.append(n)
            n += L
            stops.append(n)
        features = {lay: {f: np.concatenate(v) for f, v in fs.items()} for lay, fs in feats.items()}
        poses = Motion(ref, np.concatenate(chans), rate, name="knowledge base")
        lays = {lay: layout_entries(lay) for lay in layouts}
        return cls(poses=poses, starts=np.asarray(starts), stops=np.asarray(stops), clips=info, features=features,
                   sensors=sensors, root_forward=fwd, layouts=lays, rate=float(rate), smooth_hz=smooth_hz)

    def subset(self, keep) -> "KnowledgeBase":
        """The knowledge base of the clips where ``keep`` (M,) bool is true (leave-one-out folds)."""
        keep = np.asarray(keep, bool)
        if not keep.any():
            raise ParameterError("knowledge base subset: no clip kept")
        idx = np.concatenate([np.arange(a, b) for a, b, k in zip(self.starts, self.stops, keep) if k])
        lens = (self.stops - self.starts)[keep]
        stops = np.cumsum(lens)
        return KnowledgeBase(
            poses=self.poses[idx], starts=stops - lens, stops=stops,
            clips=[c for c, k in zip(self.clips, keep) if k],
            features={lay: {f: a[idx] for f, a in fs.items()} for lay, fs in self.features.items()},
            sensors=dict(self.sensors), root_forward=dict(self.root_forward), layouts=dict(self.layouts),
            rate=self.rate, smooth_hz=self.smooth_hz, meta=dict(self.meta))

    # ------------------------------------------------------------------ files
    def save(self, path, *, force: bool = False, sources=()) -> Path:
        """Write the knowledge base (atomically) into the project's HDF5 container."""
        with hdf5.create(path, force=force, sources=list(sources)) as f:
            g = f.create_group("knowledge_base")
            g.attrs["format"] = "kb-1"
            g.attrs["rate"] = self.rate
            g.attrs["smooth_hz"] = -1.0 if self.smooth_hz is None else float(self.smooth_hz)
            g.attrs["layouts"] = hdf5.dumps_json(self.layouts)
            hdf5.write_motion_group(g, self.poses, "motion")
            c = g.create_group("clips")
            for k in ("file", "label", "actor"):
                c.create_dataset(k, data=np.array([str(x.get(k, "")) for x in self.clips], dtype=object),
                                 dtype=hdf5.STRING_DTYPE)
            c.create_dataset("start", data=self.starts)
            c.create_dataset("stop", data=self.stops)
            fg = g.create_group("features")
            for lay, fs in self.features.items():
                lg = fg.create_group(lay)
                lg.attrs["sensors"] = json.dumps(self.sensors[lay])
                lg.attrs["root_forward"] = json.dumps([float(x) for x in self.root_forward[lay]])
                for fname, a in fs.items():
                    lg.create_dataset(fname, data=a.astype(np.float32), compression="gzip", compression_opts=4)
        return Path(path)

    @classmethod
    def load(cls, path) -> "KnowledgeBase":
        """Read a knowledge base written by :meth:`save`.

        Raises
        ------
        FormatError
            If the file is not a knowledge base, or is damaged: unreadable (corrupt, truncated)
            datasets, attributes that are not JSON, or arrays whose lengths disagree.
        """
        with hdf5.open_checked(path, "knowledge_base") as f:
            g = f["knowledge_base"]
            fmt = g.attrs.get("format")
            if fmt is not None and str(fmt) != "kb-1":
                raise FormatError(path, f"knowledge base format {fmt!r}; this motionfusion reads 'kb-1'")
            try:
                poses = hdf5.read_motion_group(g["motion"])
                c = g["clips"]
                clips = [dict(zip(("file", "label", "actor"), vals)) for vals in
                         zip(*(hdf5.read_strings(c[k]) for k in ("file", "label", "actor")))]
                feats, sensors, fwd = {}, {}, {}
                for lay, lg in g["features"].items():
                    feats[lay] = {k: lg[k][()] for k in lg}
                    sensors[lay] = json.loads(lg.attrs["sensors"])
                    fwd[lay] = np.asarray(json.loads(lg.attrs["root_forward"]))
                sh = float(g.attrs.get("smooth_hz", -1))
                starts, stops = c["start"][()], c["stop"][()]
                kb = cls(poses=poses, starts=starts, stops=stops, clips=clips, features=feats,
                         sensors=sensors, root_forward=fwd, layouts=json.loads(g.attrs["layouts"]),
                         rate=float(g.attrs["rate"]), smooth_hz=None if sh < 0 else sh, meta={"source": str(path)})
            except json.JSONDecodeError as e:
                raise FormatError(path, f"knowledge base: an attribute is not JSON ({e.msg}); the file is damaged "
                                        "— rebuild it with 'kb build'") from None
            except OSError as e:  # h5py: a chunk that cannot be read or decompressed
                if isinstance(e, FileNotFoundError):
                    raise
                raise FormatError(path, f"knowledge base: data cannot be read ({e}); the file is corrupt or "
                                        "truncated — rebuild it with 'kb build'") from None
        kb._check(path)
        return kb

    def _check(self, path) -> None:
        """Lengths that must agree in a stored knowledge base (FormatError naming what disagrees)."""
        n = self.n_frames
        st, sp = np.asarray(self.starts), np.asarray(self.stops)
        if not (len(st) == len(sp) == len(self.clips)) or len(st) == 0:
            raise FormatError(path, f"knowledge base: {len(self.clips)} clips but {len(st)} starts and {len(sp)} "
                                    "stops; the file is damaged — rebuild it with 'kb build'")
        if st[0] != 0 or sp[-1] != n or np.any(st[1:] != sp[:-1]) or np.any(sp <= st):
            raise FormatError(path, f"knowledge base: clip ranges do not tile its {n} frames; the file is damaged "
                                    "— rebuild it with 'kb build'")
        if not self.features:
            raise FormatError(path, "knowledge base: no sensor layouts stored; rebuild it with 'kb build --layouts …'")
        for lay, fs in self.features.items():
            for f, a in fs.items():
                if a.ndim != 2 or a.shape[0] != n:
                    raise FormatError(path, f"knowledge base: features/{lay}/{f} has shape {a.shape}, expected "
                                            f"({n}, d); the file is damaged — rebuild it with 'kb build'")
            if lay not in self.sensors or lay not in self.layouts:
                raise FormatError(path, f"knowledge base: layout {lay!r} has features but no sensor list; "
                                        "rebuild it with 'kb build'")

    # ------------------------------------------------------------------ synthesis data
    def layout_name(self, name) -> str:
        """The stored layout a user's ``--sensors`` value refers to."""
        if name in self.features:
            return name
        raise UnknownNameError(f"knowledge base has no features for layout {name!r} (has {', '.join(self.features)}); "
                               f"rebuild it with that layout")

    def prepare(self, skeleton=None) -> "Prepared":
        """Poses expanded for synthesis on ``skeleton`` (default: the reference skeleton)."""
        return Prepared.build(self, skeleton)


@dataclass
class Prepared:
    """Synthesis data of a knowledge base on one output skeleton (built by :meth:`KnowledgeBase.prepare`).

    Parameters
    ----------
    skeleton : Skeleton
        The output skeleton (B bones, C channels).
    channels : ndarray, shape (N, C)
        Every database frame's pose on it.
    q_local : ndarray, shape (N, B, 4)
        Joint rotations in the parent frame; for the root bone (:func:`motion_root`) its *world*
        rotation with the heading removed.
    pos : ndarray, shape (N, B, 3)
        Joint positions in the frame's heading frame (root above the origin, facing +x), m.
    vel, acc : ndarray, shape (N, B, 3)
        Joint velocities (m/s) and accelerations (m/s²) in the same frame.
    heading : ndarray, shape (N,)
        ψ of the root bone, rad.
    dpsi : ndarray, shape (N,)
        Yaw change from the previous frame, rad.
    droot : ndarray, shape (N, 3)
        Horizontal root displacement from the previous frame, in the previous frame's heading frame.
    forward : ndarray, shape (3,)
        Forward direction in the root bone's frame.
    root : int
        The root bone.
    """

    skeleton: object
    channels: np.ndarray
    q_local: np.ndarray
    pos: np.ndarray
    vel: np.ndarray
    acc: np.ndarray
    heading: np.ndarray
    dpsi: np.ndarray
    droot: np.ndarray
    forward: np.ndarray
    root: int = 0

    @classmethod
    def build(cls, kb: KnowledgeBase, skeleton=None) -> "Prepared":
        m = kb.poses if skeleton is None else onto_skeleton(kb.poses, skeleton)
        sk = m.skeleton
        q, p = m.forward_kinematics()
        fwd_w = rest_forward(sk)
        from ..sensors.layouts import _rest_frame

        r0 = motion_root(sk)
        q_rest0 = _rest_frame(sk)[0][r0]  # the rest pose, or the reference pose of rigs that do not rest standing
        f_root = rot.rotate(rot.conjugate(q_rest0), fwd_w)  # forward in the root bone's frame
        psi = heading_angle(q[:, r0], f_root)
        dt = 1.0 / kb.rate
        vel = np.zeros_like(p)
        acc = np.zeros_like(p)
        dpsi = np.zeros(len(psi))
        droot = np.zeros((len(psi), 3))
        for a, b in zip(kb.starts, kb.stops):
            pp = p[a:b]
            if b - a >= 2:
                vel[a + 1:b] = (pp[1:] - pp[:-1]) / dt
                vel[a] = vel[a + 1]
                dpsi[a + 1:b] = np.angle(np.exp(1j * (psi[a + 1:b] - psi[a:b - 1])))
                dpsi[a] = dpsi[a + 1]
                d = pp[1:, r0] - pp[:-1, r0]
                d[:, 2] = 0.0
                droot[a + 1:b] = rot.rotate(yaw_quat(-psi[a:b - 1]), d)  # in the previous frame's heading frame
                droot[a] = droot[a + 1]
            if b - a >= 3:
                acc[a + 1:b - 1] = (pp[2:] - 2 * pp[1:-1] + pp[:-2]) / dt**2
                acc[a] = acc[a + 1]
                acc[b - 1] = acc[b - 2]
        qh = yaw_quat(-psi)
        root_xy = p[:, r0].copy()
        root_xy[:, 2] = 0.0
        pos = rot.rotate(qh[:, None], p - root_xy[:, None])
        vel = rot.rotate(qh[:, None], vel)
        acc = rot.rotate(qh[:, None], acc)
        ql, _ = sk.local_transforms(m.channels)
        ql[:, r0] = rot.multiply(qh, q[:, r0])  # the root's *world* rotation without heading
        return cls(skeleton=sk, channels=m.channels, q_local=ql, pos=pos, vel=vel, acc=acc, heading=psi,
                   dpsi=dpsi, droot=droot, forward=f_root, root=r0)
