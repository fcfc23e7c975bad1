"""From mocap clips and IMU files to feature streams for motion templates (Helten 2013, ch. 4).

The thesis's Xsens suit ran at 100 Hz (§4.2); mocap clips (HDM05 and CMU: 120 Hz) get virtual
sensors in a layout (default ``thesis-ch4``: trunk, forearms, upper and lower legs), simulated at
the clip's rate with a low-pass of ``smooth_hz`` on the trajectories
(:func:`motionfusion.sensors.virtual.simulate_imu`) and then resampled to ``rate``
(:meth:`motionfusion.sensors.imu.ImuStream.resample`: linear for acc/gyr, slerp
for q).

Shapes: N samples, S sensors, f features.
"""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from ..features.motion_features import compute_features
from ..io.formats import load_clip
from ..motion import Motion
from ..sensors.imu import FIELDS, ImuStream
from ..sensors.layouts import PRESETS
from ..sensors.virtual import DEFAULT_SMOOTH_HZ, simulate_imu
from ..errors import ParameterError

DEFAULT_RATE = 100.0  # Hz, thesis §4.2
DEFAULT_LAYOUT = "thesis-ch4"


def layout_spec(sensors) -> str:
    """What to store for a layout: the preset name, or the JSON text of a layout file.

    Parameters
    ----------
    sensors : str or os.PathLike
        A preset of :mod:`motionfusion.sensors.layouts` or a layout JSON file.

    Returns
    -------
    spec : str

    Raises
    ------
    ParameterError
        If it is neither a preset nor a file.

    Examples
    --------
    >>> from motionfusion.templates.data import layout_arg, layout_spec
    >>> layout_spec("thesis-ch4")
    'thesis-ch4'
    """
    if isinstance(sensors, str) and sensors in PRESETS:
        return sensors
    p = Path(str(sensors))
    if p.is_file():
        return p.read_text()
    raise ParameterError(f"unknown sensor layout {sensors!r}: not a preset ({', '.join(PRESETS)}) and no such file")


def layout_arg(spec: str):
    """The inverse of :func:`layout_spec`: a preset name or a list of sensor dicts.

    Parameters
    ----------
    spec : str
        A stored layout spec.

    Returns
    -------
    layout : str or list of dict

    Examples
    --------
    >>> from motionfusion.templates.data import layout_arg
    >>> layout_arg("thesis-ch4"), layout_arg('{"sensors": [{"name": "hip", "bone": "root"}]}')
    ('thesis-ch4', [{'name': 'hip', 'bone': 'root'}])
    """
    if spec in PRESETS:
        return spec
    return json.loads(spec)["sensors"]


def motion_stream(motion: Motion, *, layout=DEFAULT_LAYOUT, rate: float = DEFAULT_RATE,
                  smooth_hz: float | None = DEFAULT_SMOOTH_HZ) -> ImuStream:
    """Virtual IMUs on a motion at ``rate``.

    Parameters
    ----------
    motion : Motion
        The clip.
    layout : str or list, optional
        A preset, a layout JSON path, or a stored spec (JSON text); default ``"thesis-ch4"``.
    rate : float, optional
        Output rate in Hz (default 100, the thesis's Xsens rate).
    smooth_hz : float, optional
        Low-pass of the virtual-sensor trajectories (default 10 Hz; None: none).

    Returns
    -------
    stream : ImuStream
        The layout's S sensors at ``rate``.

    Examples
    --------
    >>> from motionfusion.datasets import bundled
    >>> from motionfusion.io import read_asf, read_amc
    >>> from motionfusion.templates.data import motion_stream
    >>> sk = read_asf(bundled("hdm05", "asf", "HDM_bd.asf.gz"))
    >>> m = read_amc(bundled("hdm05", "amc", "HDM_bd_hopBothLegs1hops_001_120.amc.gz"), sk)
    >>> s = motion_stream(m)                       # 82 frames at 120 Hz → 100 Hz
    >>> s.rate, s.n_samples, s.names[:3]
    (100.0, 68, ['trunk', 'forearm_l', 'forearm_r'])
    """
    if isinstance(layout, str) and layout.lstrip().startswith("{"):
        layout = layout_arg(layout)
    s = simulate_imu(motion, layout, smooth_hz=smooth_hz)
    if isinstance(layout, list):
        s.meta["layout"] = "custom"
    if abs(s.rate - rate) > 1e-9:
        s = s.resample(rate)
    return s


def stream_at(stream: ImuStream, rate: float) -> ImuStream:
    """The stream at ``rate`` (unchanged if it already is).

    Parameters
    ----------
    stream : ImuStream
        N samples.
    rate : float
        Rate in Hz.

    Returns
    -------
    stream : ImuStream
        ``stream`` itself, or a resampled copy (:meth:`ImuStream.resample`).

    Examples
    --------
    >>> import numpy as np
    >>> from motionfusion.sensors.imu import ImuStream
    >>> from motionfusion.templates.data import stream_at
    >>> s = ImuStream(["a"], rate=50.0, gyr=np.zeros((11, 1, 3)))
    >>> stream_at(s, 50.0) is s, stream_at(s, 100.0).n_samples
    (True, 21)
    """
    if abs(stream.rate - rate) > 1e-9:
        return stream.resample(rate)
    return stream


load_clip_motion = load_clip  # one implementation, in motionfusion.io.formats


def clip_features(motion: Motion, *, features="I5A3W", layout=DEFAULT_LAYOUT, rate: float = DEFAULT_RATE,
                  smooth_hz: float | None = DEFAULT_SMOOTH_HZ) -> tuple[np.ndarray, ImuStream]:
    """Feature matrix and the virtual stream of one clip.

    Parameters
    ----------
    motion : Motion
        The clip.
    features : str or sequence, optional
        Feature set (default ``"I5A3W"``).
    layout, rate, smooth_hz
        As in :func:`motion_stream`.

    Returns
    -------
    F : ndarray, shape (N, f)
        Features of the stream.
    stream : ImuStream
        The virtual stream, N samples at ``rate``.

    Examples
    --------
    >>> from motionfusion.datasets import bundled
    >>> from motionfusion.io import read_asf, read_amc
    >>> from motionfusion.templates.data import clip_features
    >>> sk = read_asf(bundled("hdm05", "asf", "HDM_bd.asf.gz"))
    >>> m = read_amc(bundled("hdm05", "amc", "HDM_bd_hopBothLegs1hops_001_120.amc.gz"), sk)
    >>> F, s = clip_features(m[:60], features="A3W")
    >>> F.shape
    (50, 4)
    """
    s = motion_stream(motion, layout=layout, rate=rate, smooth_hz=smooth_hz)
    return compute_features(s, features=features), s


def concatenate_streams(streams, *, name: str = "") -> ImuStream:
    """Join IMU streams of the same sensors and rate end to end.

    Each keeps its own derivatives: no spikes at the joins, unlike simulating sensors on
    concatenated motions. A field missing from any stream is dropped.

    Parameters
    ----------
    streams : iterable of ImuStream
        Same sensor names and rate.
    name : str, optional
        Stored in ``meta["name"]``.

    Returns
    -------
    stream : ImuStream

    Raises
    ------
    ParameterError
        For no streams, or differing sensors or rates.

    Examples
    --------
    >>> import numpy as np
    >>> from motionfusion.sensors.imu import ImuStream
    >>> from motionfusion.templates.data import concatenate_streams
    >>> a = ImuStream(["hip"], rate=100.0, gyr=np.zeros((3, 1, 3)), acc=np.zeros((3, 1, 3)))
    >>> b = ImuStream(["hip"], rate=100.0, gyr=np.ones((2, 1, 3)))
    >>> c = concatenate_streams([a, b])
    >>> c.n_samples, c.fields()
    (5, ['gyr'])
    """
    streams = list(streams)
    if not streams:
        raise ParameterError("concatenate_streams: no streams")
    s0 = streams[0]
    for s in streams[1:]:
        if s.names != s0.names:
            raise ParameterError(f"concatenate_streams: sensors differ ({s.names} vs {s0.names})")
        if abs(s.rate - s0.rate) > 1e-9:
            raise ParameterError(f"concatenate_streams: rates differ ({s.rate} vs {s0.rate} Hz)")
    kw = {}
    for f in FIELDS:
        parts = [getattr(s, f) for s in streams]
        kw[f] = None if any(p is None for p in parts) else np.concatenate(parts)
    return ImuStream(names=s0.names, rate=s0.rate, frame=s0.frame, bones=s0.bones,
                     meta={"parts": [s.meta.get("source", "") for s in streams], "name": name}, **kw)
