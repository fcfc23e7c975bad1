"""Reader for BROAD trials (Laidig et al. 2021): one real IMU with optical reference orientation.

BROAD — the Berlin Robust Orientation Estimation Assessment Dataset — records a myon aktos-t
IMU on a rigid board together with an 8-camera Optitrack system. Each trial is one HDF5 file
with these root datasets (float64 unless noted; see ``shared/data/README.md`` §4)::

    imu_acc  (N, 3) m/s²   specific force, sensor frame (+9.8 on the up axis at rest)
    imu_gyr  (N, 3) rad/s  angular rate, sensor frame, bias NOT removed (deliberately)
    imu_mag  (N, 3) µT     magnetic field, sensor frame
    opt_quat (N, 4) 1      optical reference (w, x, y, z), sensor → ENU; NaN = no optical data
    opt_pos  (N, 3) m      optical position
    movement (N,)   bool   samples on which errors are evaluated
    attrs: sampling_rate (Hz), info (text)

:func:`read_broad` returns them as an :class:`~motionfusion.sensors.imu.ImuStream` (frame
"ENU", one sensor named after the trial) plus the reference arrays. BROAD's own evaluation is
in :mod:`motionfusion.evaluation.orientation`.

Reference: D. Laidig, M. Caruso, A. Cereatti, T. Seel, "BROAD — A Benchmark for Robust
Inertial Orientation Estimation", Data 6(7):72, 2021, doi:10.3390/data6070072.
"""
from __future__ import annotations

from pathlib import Path
from typing import NamedTuple

import h5py
import numpy as np

from ..errors import FormatError, reject_infinite
from .hdf5 import open_hdf5
from ..sensors.imu import ImuStream

__all__ = ["BroadTrial", "read_broad", "is_broad", "list_broad_trials", "BROAD_SENSOR_PARAMS"]

#: Sensor-specific settings of our filter for BROAD's myon aktos-t: its magnetometer lags the
#: gyroscope and accelerometer by about 35 ms (10 samples at 285.7 Hz). First measured on
#: trial 02 (heading RMSE vs. latency, the same optimum for VQF when its input is shifted);
#: the value is the one picked by the leave-one-trial-out protocol of
#: ``benchmarks/bench_orientation.py`` (0 or 35 ms; every fold picks 35 ms). It is a property
#: of the sensor, not of a trial: one value for every BROAD recording. Pass as
#: ``estimate_orientation(..., method="ours", **BROAD_SENSOR_PARAMS)``.
BROAD_SENSOR_PARAMS = {"mag_delay": 0.035}

_REQUIRED = {"imu_acc": 3, "imu_gyr": 3, "imu_mag": 3, "opt_quat": 4, "movement": None}


class BroadTrial(NamedTuple):
    """One BROAD trial.

    Attributes
    ----------
    name : str
        Trial name (file stem), e.g. ``"02_undisturbed_slow_rotation_B"``.
    stream : ImuStream
        One sensor (named ``name``): ``acc`` [m/s²], ``gyr`` [rad/s], ``mag`` [µT],
        ``frame="ENU"``; ``q`` is empty (it is what an estimator computes).
    opt_quat : ndarray (N, 4)
        Optical reference orientation, sensor → ENU (w, x, y, z); NaN rows where missing.
    opt_pos : ndarray (N, 3) or None
        Optical position in m.
    movement : ndarray (N,) bool
        Samples on which BROAD evaluates errors.
    rate : float
        Sampling rate in Hz.
    info : str
        The file's ``info`` attribute.
    path : str
        The file.
    """

    name: str
    stream: ImuStream
    opt_quat: np.ndarray
    opt_pos: np.ndarray | None
    movement: np.ndarray
    rate: float
    info: str
    path: str


def is_broad(path) -> bool:
    """True if ``path`` is an HDF5 file with BROAD's datasets (no exception on other files).

    Parameters
    ----------
    path : str or os.PathLike
        Any file.

    Returns
    -------
    bool

    Examples
    --------
    See :func:`read_broad`.
    """
    try:
        with h5py.File(path, "r") as f:
            return all(k in f for k in _REQUIRED) and "sampling_rate" in f.attrs
    except (OSError, ValueError):
        return False


def read_broad(path) -> BroadTrial:
    """Read one BROAD trial (HDF5).

    Parameters
    ----------
    path : str or Path
        A ``data_hdf5/<trial>.hdf5`` file of BROAD.

    Returns
    -------
    trial : BroadTrial

    Raises
    ------
    FormatError
        (a ``ValueError``) naming the file: missing file, not HDF5, a missing dataset or
        attribute, a wrong shape, non-numeric or infinite values, or a non-positive sampling
        rate.

    Examples
    --------
    >>> import os, tempfile
    >>> import h5py, numpy as np
    >>> from motionfusion.io.broad import is_broad, list_broad_trials, read_broad
    >>> tmp = tempfile.TemporaryDirectory(); p = os.path.join(tmp.name, "01_trial.hdf5")
    >>> n = 4
    >>> with h5py.File(p, "w") as f:
    ...     f.attrs["sampling_rate"] = 285.7
    ...     for k, w in (("imu_acc", 3), ("imu_gyr", 3), ("imu_mag", 3), ("opt_quat", 4)):
    ...         _ = f.create_dataset(k, data=np.zeros((n, w)))
    ...     _ = f.create_dataset("movement", data=np.ones(n, bool))
    >>> trial = read_broad(p)
    >>> trial.name, trial.rate, trial.stream.fields(), int(trial.movement.sum())
    ('01_trial', 285.7, ['acc', 'gyr', 'mag'], 4)
    >>> is_broad(p), [q.name for q in list_broad_trials(tmp.name)]
    (True, ['01_trial.hdf5'])
    >>> tmp.cleanup()
    """
    path = Path(path)
    with open_hdf5(path, "expected a BROAD trial, data_hdf5/*.hdf5") as f:
        missing = [k for k in _REQUIRED if k not in f]
        if missing:
            raise FormatError(path, f"not a BROAD trial: missing dataset(s) {', '.join(missing)} "
                                    f"(has {', '.join(sorted(f.keys())) or 'none'})")
        if "sampling_rate" not in f.attrs:
            raise FormatError(path, "not a BROAD trial: no 'sampling_rate' attribute")
        rate = float(np.asarray(f.attrs["sampling_rate"]).squeeze())
        if not (np.isfinite(rate) and rate > 0):
            raise FormatError(path, f"sampling_rate must be positive, got {rate!r}")
        arr = {}
        n = None
        for k, w in _REQUIRED.items():
            a = np.asarray(f[k][()])
            if w is None:
                a = a.reshape(-1)
            elif a.ndim != 2 or a.shape[1] != w:
                raise FormatError(path, f"dataset {k}: expected shape (N, {w}), got {a.shape}")
            if n is None:
                n = a.shape[0]
            elif a.shape[0] != n:
                raise FormatError(path, f"dataset {k}: {a.shape[0]} samples, imu_acc has {n}")
            if w is not None:
                if not np.issubdtype(a.dtype, np.number):
                    raise FormatError(path, f"dataset {k}: expected numbers, got dtype {a.dtype}")
                reject_infinite(path, f"dataset {k}", a, "BROAD marks missing data with NaN")
            arr[k] = a
        opt_pos = None
        if "opt_pos" in f:
            opt_pos = np.asarray(f["opt_pos"][()], dtype=float)
            if opt_pos.shape != (n, 3):
                raise FormatError(path, f"dataset opt_pos: expected shape ({n}, 3), got {opt_pos.shape}")
        info = f.attrs.get("info", "")
        info = info.decode() if isinstance(info, bytes) else str(info)
    name = path.stem
    stream = ImuStream(
        names=[name], rate=rate,
        acc=arr["imu_acc"].astype(float), gyr=arr["imu_gyr"].astype(float),
        mag=arr["imu_mag"].astype(float), frame="ENU",
        meta={"source": str(path), "dataset": "BROAD", "trial": name,
              "units": {"acc": "m/s^2", "gyr": "rad/s", "mag": "uT"}},
    )
    movement = arr["movement"].astype(bool)
    return BroadTrial(name=name, stream=stream, opt_quat=arr["opt_quat"].astype(float),
                      opt_pos=opt_pos, movement=movement, rate=rate, info=info, path=str(path))


def list_broad_trials(folder) -> list[Path]:
    """The BROAD trial files (``*.hdf5`` with BROAD's datasets) in ``folder``, sorted by name.

    Parameters
    ----------
    folder : str or os.PathLike
        BROAD's ``data_hdf5`` folder.

    Returns
    -------
    paths : list of Path

    Raises
    ------
    FormatError
        If ``folder`` is not a folder.

    Examples
    --------
    See :func:`read_broad`.
    """
    folder = Path(folder)
    if not folder.is_dir():
        raise FormatError(folder, "no such folder")
    return [p for p in sorted(folder.glob("*.hdf5")) if is_broad(p)]
