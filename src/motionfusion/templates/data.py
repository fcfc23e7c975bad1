"""From mocap clips and IMU files to feature streams for motion templates (Helten 2013, ch. 4).

The thesis's Xsens suit ran at 100 Hz (§4.2); mocap clips (HDM05 and CMU: 120 Hz) get virtual
sensors in a layout (default ``thesis-ch4``: trunk, forearms, upper and lower legs), simulated at
the clip's rate with a low-pass of ``smooth_hz`` on the trajectories
(:func:`motionfusion.sensors.virtual.simulate_imu`) and then resampled to ``rate``
(:meth:`motionfusion.sensors.imu.ImuStream.resample`: linear for acc/gyr, slerp
for q).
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
from ..sensors.virtual import simulate_imu
from ..errors import ParameterError

DEFAULT_RATE = 100.0  # Hz, thesis §4.2
DEFAULT_SMOOTH_HZ = 10.0  # Hz, as the retrieval database (raw 2nd differences of mocap are noise)
DEFAULT_LAYOUT = "thesis-ch4"


def layout_spec(sensors) -> str:
    """What to store for a layout: the preset name, or the JSON text of a layout file."""
    if isinstance(sensors, str) and sensors in PRESETS:
        return sensors
    p = Path(str(sensors))
    if p.is_file():
        return p.read_text()
    raise ParameterError(f"unknown sensor layout {sensors!r}: not a preset ({', '.join(PRESETS)}) and no such file")


def layout_arg(spec: str):
    """The inverse of :func:`layout_spec`: a preset name or a list of sensor dicts."""
    if spec in PRESETS:
        return spec
    return json.loads(spec)["sensors"]


def motion_stream(motion: Motion, layout=DEFAULT_LAYOUT, rate: float = DEFAULT_RATE,
                  smooth_hz: float | None = DEFAULT_SMOOTH_HZ) -> ImuStream:
    """Virtual IMUs on a motion at ``rate``; ``layout`` is a preset, a JSON path or a stored spec."""
    if isinstance(layout, str) and layout.lstrip().startswith("{"):
        layout = layout_arg(layout)
    s = simulate_imu(motion, layout, smooth_hz=smooth_hz)
    if isinstance(layout, list):
        s.meta["layout"] = "custom"
    if abs(s.rate - rate) > 1e-9:
        s = s.resample(rate)
    return s


def stream_at(stream: ImuStream, rate: float) -> ImuStream:
    """The stream at ``rate`` (unchanged if it already is)."""
    if abs(stream.rate - rate) > 1e-9:
        return stream.resample(rate)
    return stream


load_clip_motion = load_clip  # one implementation, in motionfusion.io.formats


def clip_features(motion: Motion, features="I5A3W", layout=DEFAULT_LAYOUT, rate: float = DEFAULT_RATE,
                  smooth_hz: float | None = DEFAULT_SMOOTH_HZ) -> tuple[np.ndarray, ImuStream]:
    """Feature matrix ``(frames, f)`` and the virtual stream of one clip."""
    s = motion_stream(motion, layout, rate, smooth_hz)
    return compute_features(s, features), s


def concatenate_streams(streams, name: str = "") -> ImuStream:
    """Join IMU streams of the same sensors and rate end to end (each keeps its own derivatives:
    no spikes at the joins, unlike simulating sensors on concatenated motions)."""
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
