"""Reader for the qmt full-body example recording (16 body-worn IMUs, MATLAB v5 ``.mat``).

``full_body_example_data.mat`` of the qmt toolbox (D. Laidig, B. Yang, TU Berlin; MIT) holds
real accelerometer and gyroscope data of 16 IMUs at 100 Hz for 100 s, no magnetometer, no
labels and no ground truth (``shared/data/README.md`` §5)::

    t                    (N,)    s (starts at 40 s, dt = 0.01)
    <segment>.acc        (N, 3)  m/s²
    <segment>.gyr        (N, 3)  rad/s
    <segment>.quat       (N, 4)  provenance undocumented — NOT read as an orientation

The stored ``quat`` fails a gravity check, so :func:`read_qmt_mat` ignores it unless asked
(``with_quat=True`` puts it in ``meta["quat_file"]``, never in ``q``). Orientation comes from
:func:`motionfusion.sensors.orientation.orient_stream` (6-D, since there is no magnetometer).
The qmt visualization configures the IMU boxes as ``FLU`` (x forward, y left, z up).
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from ..errors import FormatError, reject_infinite
from ..sensors.imu import ImuStream

__all__ = ["QMT_SEGMENTS", "QMT_NEIGHBOURS", "read_qmt_mat"]

#: Segments of the recording, in the file's order.
QMT_SEGMENTS = (
    "foot_left", "lower_leg_left", "upper_leg_left", "foot_right", "lower_leg_right",
    "upper_leg_right", "hip", "lower_back", "upper_back", "head", "hand_left", "forearm_left",
    "upper_arm_left", "hand_right", "forearm_right", "upper_arm_right",
)

#: Pairs of segments joined by one anatomical joint (for consistency checks between them).
QMT_NEIGHBOURS = (
    ("foot_left", "lower_leg_left"), ("lower_leg_left", "upper_leg_left"),
    ("upper_leg_left", "hip"), ("foot_right", "lower_leg_right"),
    ("lower_leg_right", "upper_leg_right"), ("upper_leg_right", "hip"),
    ("hip", "lower_back"), ("lower_back", "upper_back"), ("upper_back", "head"),
    ("upper_back", "upper_arm_left"), ("upper_arm_left", "forearm_left"),
    ("forearm_left", "hand_left"), ("upper_back", "upper_arm_right"),
    ("upper_arm_right", "forearm_right"), ("forearm_right", "hand_right"),
)


def read_qmt_mat(path, segments=None, with_quat: bool = False) -> ImuStream:
    """Read the qmt full-body ``.mat`` file into an :class:`ImuStream`.

    Parameters
    ----------
    path : str or Path
        The ``.mat`` file.
    segments : sequence of str, optional
        Segments to read (default: all 16 of :data:`QMT_SEGMENTS` that are present).
    with_quat : bool, optional
        Also keep the file's undocumented ``quat`` arrays in ``meta["quat_file"]``
        (shape (N, S, 4)); they are not a validated orientation.

    Returns
    -------
    stream : ImuStream
        S segments, N samples: ``acc`` [m/s²] and ``gyr`` [rad/s] of shape (N, S, 3), ``rate`` from ``t``,
        ``frame="ENU"`` (for orientations estimated later), ``meta["t0"]`` = first time stamp.

    Raises
    ------
    FormatError
        Naming the file: unreadable, not MATLAB, no ``t``, a missing segment or field, wrong
        shapes, infinite values, or non-uniform time stamps.

    Examples
    --------
    >>> import os, tempfile
    >>> import numpy as np, scipy.io
    >>> from motionfusion.io.qmt_mat import read_qmt_mat
    >>> n = 5
    >>> seg = {"acc": np.tile([0.0, 0.0, 9.81], (n, 1)), "gyr": np.zeros((n, 3))}
    >>> tmp = tempfile.TemporaryDirectory(); p = os.path.join(tmp.name, "qmt.mat")
    >>> scipy.io.savemat(p, {"t": 40.0 + 0.01 * np.arange(n), "hip": seg, "head": seg})
    >>> s = read_qmt_mat(p)
    >>> s.names, round(s.rate, 6), s.acc.shape, s.meta["t0"]
    (['hip', 'head'], 100.0, (5, 2, 3), 40.0)
    >>> tmp.cleanup()
    """
    import scipy.io as sio

    path = Path(path)
    if not path.is_file():
        raise FormatError(path, "no such file")
    try:
        d = sio.loadmat(path, squeeze_me=True, struct_as_record=False)
    except Exception as e:  # scipy raises ValueError/TypeError/MatReadError on junk
        raise FormatError(path, f"not a readable MATLAB .mat file ({type(e).__name__}: {e})") from None
    if "t" not in d:
        raise FormatError(path, "no time vector 't' (expected the qmt full_body_example_data.mat layout)")
    t = np.asarray(d["t"], dtype=float).reshape(-1)
    n = t.size
    if n < 2:
        raise FormatError(path, f"'t' has {n} samples")
    dt = np.diff(t)
    if not np.all(np.isfinite(dt)) or dt.min() <= 0:
        i = int(np.argmax(~(dt > 0))) + 1
        raise FormatError(path, f"'t' must increase; t[{i}] = {t[i]!r} after t[{i - 1}] = {t[i - 1]!r}")
    med = float(np.median(dt))
    if np.abs(dt - med).max() > 0.01 * med:
        i = int(np.argmax(np.abs(dt - med))) + 1
        raise FormatError(path, f"'t' is not uniformly sampled (step {dt[i - 1]:.6g} s before sample {i}, "
                                f"median {med:.6g} s)")
    if segments is None:
        segments = [s for s in QMT_SEGMENTS if s in d]
        if not segments:
            raise FormatError(path, f"none of the qmt segments ({', '.join(QMT_SEGMENTS)}) found")
    segments = list(segments)
    acc = np.empty((n, len(segments), 3))
    gyr = np.empty((n, len(segments), 3))
    quat = np.full((n, len(segments), 4), np.nan) if with_quat else None
    for j, s in enumerate(segments):
        if s not in d:
            raise FormatError(path, f"segment {s!r} not in file")
        st = d[s]
        for field, out in (("acc", acc), ("gyr", gyr)):
            if not hasattr(st, field):
                raise FormatError(path, f"segment {s!r} has no field {field!r}")
            a = np.asarray(getattr(st, field), dtype=float)
            if a.shape != (n, 3):
                raise FormatError(path, f"{s}.{field}: expected shape ({n}, 3), got {a.shape}")
            reject_infinite(path, f"{s}.{field}", a)
            out[:, j] = a
        if with_quat and hasattr(st, "quat"):
            qa = np.asarray(st.quat, dtype=float)
            if qa.shape == (n, 4):
                quat[:, j] = qa
    meta = {"source": str(path), "dataset": "qmt full_body_example_data", "t0": float(t[0]),
            "imu_axes": "FLU (qmt visualization config)", "units": {"acc": "m/s^2", "gyr": "rad/s"}}
    if with_quat:
        meta["quat_file"] = quat
    return ImuStream(names=segments, rate=1.0 / med, acc=acc, gyr=gyr, frame="ENU", meta=meta)
