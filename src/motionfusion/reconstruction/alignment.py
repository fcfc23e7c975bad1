"""Putting a real recording into the knowledge base's terms: sensor mounting and clocks.

* :func:`align_sensor_frames` — a real IMU is strapped on in some orientation; the knowledge
  base's virtual sensors follow the layout's axis rules (X along the bone, away from the body
  centre). Without a calibration pose the mounting is estimated from the data: the mean
  specific-force direction (gravity, on average over walking or standing) of each real sensor is
  turned onto that of its virtual counterpart in the knowledge base, and the remaining twist
  about it is the one (of ``n_twist`` tried) whose rotated samples lie closest to the knowledge
  base's samples of that sensor (mean nearest-neighbour distance, ``scipy.spatial.cKDTree``).
* :func:`align_to_knowledge_base` — the same, with the knowledge base's stored ``a`` feature of
  a layout as the virtual counterpart (what ``motionfusion reconstruct --mounting estimate`` runs).
* :func:`time_offset` — the clock offset between two systems from the normalized
  cross-correlation of two signals of the same motion (e.g. an ankle accelerometer's magnitude
  and the ankle marker's acceleration magnitude).

The calibration tools of the depth-tracker work (``evaluation/calibration``) cover rigid
registration and clock offsets between trajectories; this module holds only what the
IMU-to-knowledge-base step needs.

Examples
--------
>>> import numpy as np
>>> t = np.arange(0, 4, 0.01)
>>> a = np.sin(2 * np.pi * 1.3 * t) + 0.3 * np.sin(2 * np.pi * 3.1 * t)
>>> lag, corr = time_offset(t, a, t + 0.25, a, max_lag=0.5)
>>> round(lag, 2), corr > 0.99
(0.25, True)
"""
from __future__ import annotations

from dataclasses import replace

import numpy as np
from scipy.spatial import cKDTree

from .. import rotations as rot
from ..errors import ParameterError
from ..timebase import correlation_lag
from ..sensors.imu import ImuStream

__all__ = ["align_sensor_frames", "align_to_knowledge_base", "time_offset"]


def time_offset(t_a, a, t_b, b, *, max_lag: float = 1.0) -> tuple[float, float]:
    """Seconds to add to clock *a* so that signal ``a`` best matches ``b``, and the correlation.

    :func:`motionfusion.timebase.correlation_lag` on the second signal's sampling grid.

    Parameters
    ----------
    t_a, a : (N,) times (s) and samples of the first signal
    t_b, b : (M,) times (s) and samples of the second signal
    max_lag : float
        Search range ±max_lag seconds, in steps of the second signal's sampling period.

    Returns
    -------
    (lag_s, correlation)
    """
    t_b = np.asarray(t_b, float)
    step = float(np.median(np.diff(t_b)))
    if not step > 0:
        raise ParameterError("time_offset: the second signal's times must increase")
    return correlation_lag(t_b, b, t_a, a, max_lag=max_lag, rate=1.0 / step, min_overlap=0.5)


def align_sensor_frames(stream: ImuStream, kb_acc: np.ndarray, *, n_twist: int = 72) -> tuple[ImuStream, np.ndarray]:
    """Rotate each real sensor's readings into its virtual counterpart's frame (see module docstring).

    Parameters
    ----------
    stream : ImuStream
        The real sensors, in the knowledge base's sensor order, with ``acc``.
    kb_acc : (N, S, 3)
        The knowledge base's accelerations of the same sensors (any scale: only directions and
        relative sizes matter, e.g. the ``a`` feature reshaped).
    n_twist : int
        Twist angles tried about the gravity direction.

    Returns
    -------
    stream : ImuStream
        ``acc``, ``gyr``, ``mag`` rotated by R_s (real → virtual frame), ``q`` by q ∘ R_sᵀ.
    q_virtual_real : (S, 4)
    """
    if stream.acc is None:
        raise ParameterError("align_sensor_frames needs accelerations")
    kb_acc = np.asarray(kb_acc, float)
    S = stream.n_sensors
    if kb_acc.ndim != 3 or kb_acc.shape[1] != S:
        raise ParameterError(f"align_sensor_frames: kb_acc must be (N, {S}, 3), got {kb_acc.shape}")
    scale = np.nanmedian(np.linalg.norm(stream.acc, axis=-1)) / np.nanmedian(np.linalg.norm(kb_acc, axis=-1))
    out = np.empty((S, 4))
    for s in range(S):
        real = stream.acc[:, s]
        real = real[np.all(np.isfinite(real), axis=1)]
        virt = kb_acc[:, s] * scale
        g_r = real.mean(0) / np.linalg.norm(real.mean(0))
        g_v = virt.mean(0) / np.linalg.norm(virt.mean(0))
        q0 = rot.from_two_vectors(g_r, g_v)
        tree = cKDTree(virt)
        best, best_q = np.inf, q0
        for ang in np.linspace(0, 2 * np.pi, n_twist, endpoint=False):
            q = rot.multiply(rot.from_axis_angle(g_v, ang), q0)
            d, _ = tree.query(rot.rotate(q, real), k=1)
            m = float(np.mean(d))
            if m < best:
                best, best_q = m, q
        out[s] = best_q
    kw = {}
    for f in ("acc", "gyr", "mag"):
        a = getattr(stream, f)
        if a is not None:
            kw[f] = rot.rotate(out[None], a)
    if stream.q is not None:
        kw["q"] = rot.multiply(stream.q, rot.conjugate(out)[None])
    meta = dict(stream.meta)
    meta["sensor_alignment"] = {n: out[i].tolist() for i, n in enumerate(stream.names)}
    return replace(stream, meta=meta, **kw), out


def align_to_knowledge_base(stream: ImuStream, kb, layout: str, *, n_twist: int = 72) -> tuple[ImuStream, np.ndarray]:
    """:func:`align_sensor_frames` against the virtual sensors a knowledge base stores for ``layout``.

    Parameters
    ----------
    stream : ImuStream
        The layout's sensors, in the layout's order (``kb.sensors[layout]``), with ``acc`` (m/s²).
    kb : KnowledgeBase
        Its ``a`` feature of ``layout`` (accelerations / C_A, (N, 3 S)) gives the virtual samples.
    layout : str
    n_twist : int
        Twist angles tried about the gravity direction.

    Returns
    -------
    stream : ImuStream
        Readings rotated into the virtual sensors' frames (``meta["sensor_alignment"]``).
    q_virtual_real : (S, 4)

    Examples
    --------
    A sensor strapped on turned by 90° about its X axis is turned back:

    >>> from motionfusion.datasets import bundled
    >>> from motionfusion.io.asf_amc import read_amc, read_asf
    >>> from motionfusion.reconstruction.knowledge import KnowledgeBase, simulate_layout
    >>> from motionfusion import rotations as rot
    >>> sk = read_asf(bundled("hdm05", "asf", "HDM_bd.asf.gz"))
    >>> m = read_amc(bundled("hdm05", "amc", "HDM_bd_kickLFront1Reps_001_120.amc.gz"), sk)
    >>> kb = KnowledgeBase.from_motions([m], layouts=("tautges2011",), rate=30.0)
    >>> s, _ = simulate_layout(m, "tautges2011", rate=30.0)
    >>> turn = rot.from_axis_angle(np.array([1.0, 0, 0]), np.pi / 2)
    >>> mounted = replace(s, acc=rot.rotate(turn, s.acc), q=None, gyr=None, mag=None)
    >>> back, q = align_to_knowledge_base(mounted, kb, "tautges2011")
    >>> bool(np.degrees(rot.angle(rot.multiply(q[0], turn))) < 10)
    True
    """
    from ..errors import UnknownNameError
    from ..features.inertial import C_A

    if layout not in kb.features or "a" not in kb.features[layout]:
        raise UnknownNameError(f"knowledge base has no 'a' feature for layout {layout!r} (has {', '.join(kb.features)})")
    S = len(kb.sensors[layout])
    if stream.n_sensors != S:
        raise ParameterError(f"align_to_knowledge_base: the stream has {stream.n_sensors} sensors, layout {layout!r} "
                             f"{S} ({', '.join(kb.sensors[layout])})")
    kb_acc = kb.features[layout]["a"].reshape(kb.n_frames, S, 3) * C_A  # float32 as stored (align_sensor_frames casts)
    return align_sensor_frames(stream, kb_acc, n_twist=n_twist)
