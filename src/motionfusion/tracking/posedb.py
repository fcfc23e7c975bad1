"""Pose database of the depth tracker (Baak et al. 2011; thesis §5.3: recomputed on the subject's body).

Build (:func:`build_posedb`): mocap clips (HDM05 / CMU / any reader of :mod:`motionfusion.io`)
are resampled to ``rate`` and retargeted onto the body of shape φ
(:func:`motionfusion.body.retarget`) — every pose is recomputed on the personalized skeleton and
mesh, as in the thesis. For every pose the database keeps

* the five **end-effector points** — surface vertices of the (decimated) mesh at the top of the
  head, the tips of the hands and the tips of the feet, where geodesic extrema land;
* the body **centre** c (mean of all mesh vertices; linear in the bone transforms, so it costs
  nothing) and the **heading** ψ (front direction = hips' left→right axis turned by 90°);
* the pose **normalized** for heading and position: everything turned about the vertical by −ψ
  around c (for the root's Rz·Ry·Rx channels that is ``rz −= ψ``), the root joint relative to c.

Features: the five end effectors relative to c in the normalized frame (15-D, "full"), and, for
frames where the feet are not seen (upper bodies, like the Skeltrack data), the hands relative
to the head (6-D, "upper"). Both go into k-d trees.

**k-d tree: pykdtree where installed, else scipy's ``cKDTree``** (``kdtree="auto"``). The tracker
asks one 15-D point at a time, where per-call overhead dominates; ``benchmarks/bench_tracking.py``
measures both on the same database and queries (same answers): single queries into ~12 000 poses
take ≈6 µs with pykdtree vs ≈18 µs with cKDTree, builds ≈0.6 ms vs ≈1.6 ms, on one core. Either
is far below the per-frame budget; ``kdtree="scipy"`` forces cKDTree (no extra dependency).

At query time the observed centre is the centroid of the seen (front) surface; the database
stores the typical offset from that centroid to c (``centre_offset``: along the viewing direction
and vertically), measured by rendering database poses once at build time.

File: group ``/posedb`` of the project container::

    /posedb   attrs: rate, n_poses, phi (R,), body_model, effector_vertices (5,), labels,
                     centre_offset (2,) [m], sources (JSON)
        channels   (N, C) float32  normalized poses [rad, m] of body.skeleton(phi)
        effectors  (N, 5, 3) float32  normalized end effectors relative to c [m]
        root_rel   (N, 3) float32  normalized root joint relative to c [m]
        heading    (N,) float32  ψ of the source pose [rad]
        clip       (N,) int32  index into clip_names;  clip_names (K,) str
        channel_names (C,) str;  lo, hi (C,) joint limits from the database (± margin)

Examples
--------
>>> from motionfusion.body import load
>>> from motionfusion.datasets import bundled
>>> from motionfusion.io.asf_amc import read_amc, read_asf
>>> sk = read_asf(bundled("hdm05", "asf", "HDM_bd.asf.gz"))
>>> clip = read_amc(bundled("hdm05", "amc", "HDM_bd_squat1Reps_001_120.amc.gz"), sk)
>>> db = build_posedb([clip], load(), None, rate=30.0, render_offset=False)
>>> db.n_poses > 20, db.effectors.shape[1:]
(True, (5, 3))
>>> d, i = db.query(db.effectors[3].ravel())      # a pose finds itself
>>> int(i[0]), float(d[0]) < 1e-6
(3, True)
"""
from __future__ import annotations

import json
from dataclasses import dataclass, field

import numpy as np

from .. import rotations as rot
from ..errors import FormatError, ParameterError
from ..progress import track as _progress
from .extrema import LABELS

__all__ = ["PoseDatabase", "build_posedb", "effector_vertices", "write_posedb", "read_posedb", "body_centre_weights",
           "pose_features"]

POSEDB_FORMAT = 1


def effector_vertices(body) -> np.ndarray:
    """Decimated-mesh vertex indices (5,) of the end effectors in :data:`LABELS` order.

    Head: the highest vertex of the head; hand / foot: the vertex of the hand / foot bones
    farthest from the shoulder / hip joint in the standard pose (fingertip, toe tip).

    Parameters
    ----------
    body : BodyModel

    Returns
    -------
    ids : ndarray of int, shape (5,)
        Vertex indices of head, lhand, rhand, lfoot, rfoot.

    Examples
    --------
    >>> from motionfusion.body import load
    >>> body = load()
    >>> V = body.shape(None, mesh="decimated")[effector_vertices(body)]
    >>> np.round(V[:, 2], 1).tolist(), bool(V[1, 1] > 0 > V[2, 1])   # head top, hands, soles; left at +y
    ([1.7, 0.9, 0.9, 0.0, 0.0], True)
    """
    m = body.decimated
    V = body.shape(None, mesh="decimated")
    dom = m.skin_index[np.arange(m.n_vertices), np.argmax(m.skin_weight, axis=1)]
    h = body.joints(None)
    out = []
    head = np.flatnonzero(dom == body.bone_index("head"))
    out.append(int(head[np.argmax(V[head, 2])]))
    for side in "lr":
        bones = [body.bone_index(side + n) for n in ("hand", "fingers", "thumb", "wrist")]
        sel = np.flatnonzero(np.isin(dom, bones))
        sh = h[body.bone_index(side + "humerus")]
        out.append(int(sel[np.argmax(np.linalg.norm(V[sel] - sh, axis=1))]))
    for side in "lr":
        bones = [body.bone_index(side + n) for n in ("foot", "toes")]
        sel = np.flatnonzero(np.isin(dom, bones))
        hip = h[body.bone_index(side + "femur")]
        out.append(int(sel[np.argmax(np.linalg.norm(V[sel] - hip, axis=1))]))
    return np.array([out[0], out[1], out[2], out[3], out[4]], dtype=np.int64)


def body_centre_weights(body, phi):
    """(m (B, 3), s (B,)) with the mean vertex c = Σ_b R_b m_b + s_b t_b for bone transforms (R, t).

    The mean of linearly skinned vertices is linear in the bone transforms, so the body centre
    of any pose costs one small sum.

    Parameters
    ----------
    body : BodyModel
    phi : array_like, shape (R,), or None
        Body shape.

    Returns
    -------
    m : ndarray, shape (B, 3)
        Skinning-weighted mean rest vertex per bone, divided by the vertex count (m).
    s : ndarray, shape (B,)
        Each bone's share of the total skinning weight (they sum to 1).

    Examples
    --------
    >>> from motionfusion.body import load
    >>> body = load()
    >>> m, s = body_centre_weights(body, None)
    >>> c = m.sum(axis=0)                                   # identity transforms: the rest pose
    >>> bool(np.allclose(c, body.shape(None, mesh="decimated").mean(axis=0))), round(float(s.sum()), 6)
    (True, 1.0)
    """
    m = body.decimated
    V = body.shape(phi, mesh="decimated")
    W = m.dense_weights(body.n_bones)  # (P, B)
    return (W.T @ V) / m.n_vertices, W.sum(0) / m.n_vertices


def _heading_from_joints(body, p):
    """Heading ψ (N,) of joint positions (N, B, 3): front = hips' left axis turned by −90°."""
    left = p[:, body.bone_index("lfemur")] - p[:, body.bone_index("rfemur")]
    return np.arctan2(-left[:, 0], left[:, 1])


def _rz(psi):
    c, s = np.cos(psi), np.sin(psi)
    R = np.zeros(np.shape(psi) + (3, 3))
    R[..., 0, 0] = c
    R[..., 0, 1] = -s
    R[..., 1, 0] = s
    R[..., 1, 1] = c
    R[..., 2, 2] = 1.0
    return R


def pose_features(effectors) -> tuple[np.ndarray, np.ndarray]:
    """(full (N, 15), upper (N, 6)) features of normalized end effectors (N, 5, 3).

    Parameters
    ----------
    effectors : array_like, shape (N, 5, 3)
        End effectors (order of :data:`~.extrema.LABELS`) relative to the body centre, normalized.

    Returns
    -------
    full : ndarray, shape (N, 15)
        All five, stacked.
    upper : ndarray, shape (N, 6)
        The hands relative to the head (for frames without the feet).

    Examples
    --------
    >>> e = np.zeros((1, 5, 3)); e[0, 0] = [0, 0, 0.7]; e[0, 1] = [0, 0.5, 0.2]; e[0, 2] = [0, -0.5, 0.2]
    >>> full, upper = pose_features(e)
    >>> full.shape, np.round(upper, 6).tolist()
    ((1, 15), [[0.0, 0.5, -0.5, 0.0, -0.5, -0.5]])
    """
    e = np.asarray(effectors, dtype=float)
    full = e.reshape(e.shape[0], 15)
    upper = np.concatenate([e[:, 1] - e[:, 0], e[:, 2] - e[:, 0]], axis=1)
    return full, upper


def head_features(effectors) -> np.ndarray:
    """(N, 12): hands and feet relative to the head end effector (no body centre needed)."""
    e = np.asarray(effectors, dtype=float)
    return (e[:, 1:] - e[:, :1]).reshape(e.shape[0], 12)


@dataclass
class PoseDatabase:
    """Normalized poses of one body with their end-effector features (see the module notes).

    Build with :func:`build_posedb`; k-d trees over the features are built on the first query.

    Parameters
    ----------
    channels : ndarray, shape (N, C)
        Normalized poses (heading removed, root translation 0) of ``body.skeleton(phi)``.
    effectors : ndarray, shape (N, 5, 3)
        Normalized end effectors relative to the body centre c (m).
    root_rel : ndarray, shape (N, 3)
        Normalized root joint relative to c (m).
    heading : ndarray, shape (N,)
        ψ of the source poses (rad).
    clip : ndarray of int, shape (N,)
        Index into ``clip_names``.
    clip_names : list of str
    channel_names : list of str
    phi : ndarray, shape (R,)
        The body shape.
    rate : float
        Rate the clips were sampled at (Hz).
    effector_ids : ndarray of int, shape (5,)
        Vertex ids of the end effectors.
    lo, hi : ndarray, shape (C,)
        Joint limits (the database's range ± margin; ±inf for the root).
    centre_offset : ndarray, shape (2,)
        Offset from the seen surface's centroid to c (along the view, vertically; m).
    meta : dict
    kdtree : {"auto", "pykdtree", "scipy"}
        k-d tree implementation.

    Examples
    --------
    >>> names = ["root.tx", "root.ty", "root.tz", "root.rx", "root.ry", "root.rz"]     # a root-only body
    >>> e = np.zeros((2, 5, 3)); e[:, 0, 2] = 0.7; e[1] += 0.1                           # two poses
    >>> db = PoseDatabase(np.zeros((2, 6)), e, np.tile([0.1, 0, -0.2], (2, 1)), np.zeros(2), np.zeros(2, int),
    ...                   ["clip"], names, np.zeros(13), 30.0, np.arange(5), np.full(6, -np.inf), np.full(6, np.inf))
    >>> d, i = db.query(e[1].ravel())
    >>> db.n_poses, int(i[0]), float(d[0])
    (2, 1, 0.0)
    >>> np.round(db.hypothesis(0, np.pi / 2, centre=[1.0, 2.0, 0.9]), 4).tolist()   # turned 90°, placed
    [1.0, 2.1, 0.7, 0.0, 0.0, 1.5708]
    """

    channels: np.ndarray  # (N, C) normalized
    effectors: np.ndarray  # (N, 5, 3)
    root_rel: np.ndarray  # (N, 3)
    heading: np.ndarray  # (N,)
    clip: np.ndarray  # (N,)
    clip_names: list
    channel_names: list
    phi: np.ndarray
    rate: float
    effector_ids: np.ndarray
    lo: np.ndarray
    hi: np.ndarray
    centre_offset: np.ndarray = field(default_factory=lambda: np.zeros(2))
    meta: dict = field(default_factory=dict)
    kdtree: str = "auto"

    def __post_init__(self):
        self._trees = None

    @property
    def n_poses(self) -> int:
        """N, the number of poses."""
        return int(self.channels.shape[0])

    def _tree(self, which: str):
        if self._trees is None:
            full, upper = pose_features(self.effectors)
            head = head_features(self.effectors)
            kind = self.kdtree
            if kind == "auto":
                try:
                    import pykdtree.kdtree  # noqa: F401

                    kind = "pykdtree"
                except ImportError:
                    kind = "scipy"
            if kind == "pykdtree":
                from pykdtree.kdtree import KDTree

                self._trees = {"full": KDTree(np.ascontiguousarray(full, dtype=float)),
                               "upper": KDTree(np.ascontiguousarray(upper, dtype=float)),
                               "head": KDTree(np.ascontiguousarray(head, dtype=float))}
            else:
                from scipy.spatial import cKDTree

                self._trees = {"full": cKDTree(full), "upper": cKDTree(upper), "head": cKDTree(head)}
        return self._trees[which]

    def query(self, feature, *, which: str = "full", k: int = 1):
        """(distances (k,), indices (k,)) of the nearest poses to one feature vector.

        Parameters
        ----------
        feature : array_like, shape (15,), (6,) or (12,)
            A ``"full"``, ``"upper"`` or ``"head"`` feature vector.
        which : {"full", "upper", "head"}
            The feature set (:func:`pose_features`; ``"head"``: hands and feet relative to the head).
        k : int
            Neighbours.

        Returns
        -------
        distances : ndarray, shape (k,)
        indices : ndarray of int, shape (k,)
        """
        f = np.ascontiguousarray(np.asarray(feature, dtype=float).reshape(1, -1))
        t = self._tree(which)
        d, i = t.query(f, k=k)
        return np.atleast_1d(np.asarray(d, float).ravel()), np.atleast_1d(np.asarray(i).ravel()).astype(np.int64)

    def hypothesis(self, i: int, psi: float, centre=None, head=None, rest_root=None) -> np.ndarray:
        """Channels (C,) of pose ``i`` turned to heading ``psi`` and placed at the observed body
        centre (``centre``) or, for upper-body lookups, with its head end effector at ``head``.

        Parameters
        ----------
        i : int
            Database pose.
        psi : float
            Heading in radians.
        centre : array_like, shape (3,), optional
            Observed body centre (world, m).
        head : array_like, shape (3,), optional
            Observed head end effector instead of the centre.
        rest_root : array_like, shape (3,), optional
            The rest root joint, subtracted from the root translation channels.

        Returns
        -------
        channels : ndarray, shape (C,)
        """
        ch = self.channels[i].astype(float).copy()
        Rz = _rz(psi)
        if head is not None:
            root = np.asarray(head, float) + Rz @ (self.root_rel[i] - self.effectors[i, 0])
        else:
            root = np.asarray(centre, float) + Rz @ self.root_rel[i]
        ch[3:6] = _wrap(ch[3:6])
        ch[5] = _wrap(ch[5] + psi)
        ch[0:3] = root - (0.0 if rest_root is None else rest_root)
        return ch


def _wrap(a):
    return (np.asarray(a) + np.pi) % (2 * np.pi) - np.pi


def build_posedb(motions, body, phi=None, *, rate: float = 30.0, max_poses: int = 50_000, margin: float = 0.15,
                 progress=False, render_offset: bool = True) -> PoseDatabase:
    """Pose database of ``motions`` retargeted onto the body of shape ``phi``.

    Parameters
    ----------
    motions : sequence of Motion
        Any skeleton :func:`motionfusion.body.retarget` understands (ASF names or the CMU rig).
    body : BodyModel
    phi : array_like, shape (R,), or None
        Shape of the subject (None: the mean body, the "generic" tracker of Baak et al.).
    rate : float, keyword-only
        Motions are resampled to this rate (Hz) before sampling poses.
    max_poses : int, keyword-only
        Evenly thinned to at most this many poses.
    margin : float, keyword-only
        Joint limits are the database's per-channel range widened by this many radians.
    progress : bool or callable, keyword-only
        Progress over the motions.
    render_offset : bool, keyword-only
        Measure ``centre_offset`` by rendering 24 database poses (else zeros).

    Returns
    -------
    db : PoseDatabase

    Raises
    ------
    ParameterError
        No poses.

    Examples
    --------
    >>> from motionfusion.body import load
    >>> from motionfusion.datasets import bundled
    >>> from motionfusion.io.asf_amc import read_amc, read_asf
    >>> clip = read_amc(bundled("hdm05", "amc", "HDM_dg_squat1Reps_025_120.amc.gz"),
    ...                 read_asf(bundled("hdm05", "asf", "HDM_dg.asf.gz")))          # 179 frames at 120 Hz
    >>> db = build_posedb([clip], load(), rate=30.0, render_offset=False)
    >>> db.n_poses, db.channels.shape[1], float(np.abs(db.channels[:, :3]).max())   # root at 0: normalized
    (45, 96, 0.0)
    """
    from ..body.retarget import retarget
    from ..body.model import skin_vertices

    phi = body._phi(phi)
    chans, clip, names = [], [], []
    for k, m in enumerate(_progress(list(motions), progress=progress, desc="retargeting")):
        if m.n_frames == 0:
            continue
        if m.rate > rate * 1.01:
            m = m.resample(rate)
        bm = retarget(m, body, phi)
        ok = np.all(np.isfinite(bm.channels), axis=1)
        chans.append(bm.channels[ok])
        clip.append(np.full(int(ok.sum()), k, dtype=np.int32))
        names.append(str(m.meta.get("source", m.name)))
    if not chans:
        raise ParameterError("build_posedb: no poses (empty motions)")
    ch = np.concatenate(chans)
    cl = np.concatenate(clip)
    if ch.shape[0] > max_poses:
        sel = np.unique(np.linspace(0, ch.shape[0] - 1, max_poses).astype(np.int64))
        ch, cl = ch[sel], cl[sel]
    N = ch.shape[0]
    sk = body.skeleton(phi)
    eff_ids = effector_vertices(body)
    mesh = body.decimated
    Vr = body.shape(phi, mesh="decimated")[eff_ids]
    h = body.joints(phi)
    mb, sb = body_centre_weights(body, phi)
    eff = np.empty((N, 5, 3))
    cen = np.empty((N, 3))
    proot = np.empty((N, 3))
    psi = np.empty(N)
    for a in range(0, N, 4096):
        q, p = sk.forward_kinematics(ch[a:a + 4096])
        R = rot.to_matrix(q)
        t = p - np.einsum("nbij,bj->nbi", R, h)
        eff[a:a + 4096] = skin_vertices(Vr, mesh.skin_index[eff_ids], mesh.skin_weight[eff_ids], R, t)
        cen[a:a + 4096] = np.einsum("nbij,bj->ni", R, mb) + np.einsum("b,nbi->ni", sb, t)
        proot[a:a + 4096] = p[:, 0]
        psi[a:a + 4096] = _heading_from_joints(body, p)
    Rn = _rz(-psi)
    eff_n = np.einsum("nij,nkj->nki", Rn, eff - cen[:, None])
    root_n = np.einsum("nij,nj->ni", Rn, proot - cen)
    chn = ch.copy()
    chn[:, 3:6] = _wrap(chn[:, 3:6])
    chn[:, 5] = _wrap(chn[:, 5] - psi)
    chn[:, 0:3] = 0.0
    lo = ch.min(0) - margin
    hi = ch.max(0) + margin
    lo[:6], hi[:6] = -np.inf, np.inf  # the root moves and turns freely
    db = PoseDatabase(chn.astype(np.float32), eff_n.astype(np.float32), root_n.astype(np.float32),
                      psi.astype(np.float32), cl, names, list(sk.channel_names), phi, float(rate), eff_ids, lo, hi,
                      meta={"n_clips": len(names)})
    if render_offset:
        db.centre_offset = _measure_centre_offset(db, body)
    return db


def _measure_centre_offset(db: PoseDatabase, body, n: int = 24) -> np.ndarray:
    """Median (along the view, vertical) offset from the centroid of the seen surface to c."""
    from ..sensors.depth_camera import KINECT_V1_320x240, depth_to_points, look_at
    from ..sensors.raster import render_depth

    rest_root = body.joints(db.phi)[0]
    pick = np.linspace(0, db.n_poses - 1, min(n, db.n_poses)).astype(int)
    cam = look_at([3.0, 0.0, 0.2], [0.0, 0.0, 0.0])
    faces = body.decimated.faces
    out = []
    for i in pick:
        ch = db.hypothesis(int(i), 0.0, centre=np.zeros(3), rest_root=rest_root)
        V = body.pose(db.phi, ch).vertices
        z, _ = render_depth(V, faces, KINECT_V1_320x240, cam, cull_backfaces=True)
        pts = depth_to_points(z, KINECT_V1_320x240, cam, flat=True)
        if len(pts) < 50:
            continue
        pbar = pts.mean(axis=0)
        out.append([pbar[0], -pbar[2]])  # c − p̄ along the view direction (−x here), and vertically
    if not out:
        return np.zeros(2)
    o = np.median(np.asarray(out), axis=0)
    return np.array([o[0], o[1]])


# ------------------------------------------------------------------------------ file
def write_posedb(path, db: PoseDatabase, *, force: bool = False, sources=()) -> None:
    """Write ``db`` as group ``/posedb`` of a new project container (atomic).

    Parameters
    ----------
    path : path
        The file to write.
    db : PoseDatabase
    force : bool, keyword-only
        Replace an existing file.
    sources : sequence of str, keyword-only
        Source files recorded in the container.

    Raises
    ------
    OutputExistsError
        ``path`` exists and ``force`` is false.

    Examples
    --------
    >>> import h5py, os, tempfile
    >>> names = ["root.tx", "root.ty", "root.tz", "root.rx", "root.ry", "root.rz"]     # a root-only body
    >>> e = np.zeros((2, 5, 3)); e[:, 0, 2] = 0.7; e[1] += 0.1                           # two poses
    >>> db = PoseDatabase(np.zeros((2, 6)), e, np.tile([0.1, 0, -0.2], (2, 1)), np.zeros(2), np.zeros(2, int),
    ...                   ["clip"], names, np.zeros(13), 30.0, np.arange(5), np.full(6, -np.inf), np.full(6, np.inf))
    >>> tmp = tempfile.TemporaryDirectory(); p = os.path.join(tmp.name, "posedb.h5")
    >>> write_posedb(p, db)
    >>> with h5py.File(p) as f:
    ...     int(f["posedb"].attrs["n_poses"]), f["posedb/effectors"].attrs["units"]
    (2, 'm')
    >>> back = read_posedb(p, kdtree="scipy")                                  # and back
    >>> np.array_equal(back.effectors, e), back.channel_names == names, int(back.query(e[1].ravel())[1][0])
    (True, True, 1)
    >>> tmp.cleanup()
    """
    from ..io import hdf5

    with hdf5.create(path, force=force, sources=list(sources)) as f:
        g = f.create_group("posedb")
        g.attrs["posedb_format"] = POSEDB_FORMAT
        g.attrs["rate"] = db.rate
        g.attrs["n_poses"] = db.n_poses
        g.attrs["phi"] = np.asarray(db.phi, float)
        g.attrs["effector_vertices"] = np.asarray(db.effector_ids, np.int64)
        g.attrs["labels"] = json.dumps(list(LABELS))
        g.attrs["centre_offset"] = np.asarray(db.centre_offset, float)
        g.attrs["meta"] = hdf5.dumps_json(db.meta)
        for k, v, u in (("channels", db.channels, "rad, m"), ("effectors", db.effectors, "m"),
                        ("root_rel", db.root_rel, "m"), ("heading", db.heading, "rad")):
            g.create_dataset(k, data=v, compression="gzip", compression_opts=4).attrs["units"] = u
        g.create_dataset("clip", data=np.asarray(db.clip, np.int32))
        g.create_dataset("clip_names", data=np.array(db.clip_names, dtype=object), dtype=hdf5.STRING_DTYPE)
        g.create_dataset("channel_names", data=np.array(db.channel_names, dtype=object), dtype=hdf5.STRING_DTYPE)
        g.create_dataset("lo", data=np.asarray(db.lo, float)).attrs["units"] = "rad, m"
        g.create_dataset("hi", data=np.asarray(db.hi, float)).attrs["units"] = "rad, m"


def read_posedb(path, *, kdtree: str = "auto") -> PoseDatabase:
    """Read a pose database written by :func:`write_posedb`.

    Parameters
    ----------
    path : path
    kdtree : {"auto", "pykdtree", "scipy"}, keyword-only
        k-d tree implementation of the result.

    Returns
    -------
    db : PoseDatabase

    Raises
    ------
    FormatError
        No ``/posedb`` group, another ``posedb_format``, or a missing dataset.

    Examples
    --------
    A container without ``/posedb`` is refused (a round trip is in :func:`write_posedb`):

    >>> import os, tempfile
    >>> from motionfusion.errors import FormatError
    >>> from motionfusion.io import hdf5
    >>> tmp = tempfile.TemporaryDirectory(); p = os.path.join(tmp.name, "track.h5")
    >>> with hdf5.create(p) as f:
    ...     _ = f.create_group("tracking")
    >>> try:
    ...     read_posedb(p)
    ... except FormatError as err:
    ...     print("posedb" in str(err))
    True
    >>> tmp.cleanup()
    """
    from ..io import hdf5

    with hdf5.open_checked(path, "posedb") as f:
        g = f["posedb"]
        v = int(g.attrs.get("posedb_format", 0))
        if v != POSEDB_FORMAT:
            raise FormatError(path, f"/posedb has posedb_format {v}; this motionfusion reads {POSEDB_FORMAT}")
        for k in ("channels", "effectors", "root_rel", "heading", "clip", "channel_names", "lo", "hi"):
            if k not in g:
                raise FormatError(path, f"/posedb lacks the dataset {k!r}")
        db = PoseDatabase(g["channels"][()], g["effectors"][()], g["root_rel"][()], g["heading"][()], g["clip"][()],
                          hdf5.read_strings(g["clip_names"]) if "clip_names" in g else [],
                          hdf5.read_strings(g["channel_names"]), np.asarray(g.attrs["phi"], float),
                          float(g.attrs["rate"]), np.asarray(g.attrs["effector_vertices"], np.int64), g["lo"][()],
                          g["hi"][()], np.asarray(g.attrs.get("centre_offset", np.zeros(2)), float),
                          json.loads(g.attrs.get("meta", "{}")), kdtree)
    return db
