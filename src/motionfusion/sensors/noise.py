"""IMU sensor-noise model: white noise, constant bias and bias drift (random walk).

For each of acc, gyr, mag and every sensor independently::

    y[t] = x[t] + b₀ + w_b[t] + n[t]
    n[t]   ~ N(0, σ²),  σ = noise_density · √(rate / 2)        (white noise, band-limited)
    b₀     ~ N(0, bias²)                                          (turn-on bias, per sensor)
    w_b[t] = w_b[t−1] + N(0, bias_walk² / rate)                   (bias random walk)

Default parameters are of the order of the Xsens MTx datasheet (the sensors of the thesis,
§3.4, §4.2, §6.2): accelerometer noise density 0.002 m/s²/√Hz, gyroscope 0.05 °/s/√Hz,
magnetometer 0.5 mGauss/√Hz = 0.05 µT/√Hz; turn-on bias 0.02 m/s², 0.5 °/s, 0.1 µT; bias
instability modelled as a random walk of 0.001 m/s²/√s, 0.02 °/s/√s, 0.01 µT/√s. Orientation
``q`` and position are not perturbed (use an orientation filter on the noisy raw signals to
get realistic orientation errors, ``motionfusion.sensors.orientation``).

Shapes: N samples, S sensors.
"""
from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from ..errors import ParameterError, check_finite
from .imu import ImuStream

DEG = np.pi / 180.0


@dataclass(frozen=True)
class ChannelNoise:
    """Noise of one measured quantity, in that quantity's SI unit.

    Parameters
    ----------
    density : float, optional
        White-noise density (unit/√Hz).
    bias : float, optional
        1σ of the turn-on bias (unit), one draw per sensor and axis.
    bias_walk : float, optional
        Bias random walk (unit/√s).

    Examples
    --------
    >>> import numpy as np
    >>> from motionfusion.sensors.noise import ChannelNoise
    >>> n = ChannelNoise(density=0.01).sample((20000, 1, 3), rate=200.0, rng=np.random.default_rng(0))
    >>> round(float(n.std()), 2)  # 0.01 · √(200 / 2)
    0.1
    """

    density: float = 0.0  # unit / √Hz
    bias: float = 0.0  # unit (1σ of the turn-on bias)
    bias_walk: float = 0.0  # unit / √s

    def sample(self, shape, rate: float, rng: np.random.Generator) -> np.ndarray:
        """Noise samples for an array of the given shape.

        Parameters
        ----------
        shape : tuple of int
            ``(N, S, 3)``.
        rate : float
            Sampling rate in Hz.
        rng : numpy.random.Generator
            Random source.

        Returns
        -------
        noise : ndarray, shape (N, S, 3)
            White noise + turn-on bias + bias random walk.
        """
        n, s, k = shape
        out = np.zeros(shape)
        if self.density:
            out += rng.normal(0.0, self.density * np.sqrt(rate / 2.0), shape)
        if self.bias:
            out += rng.normal(0.0, self.bias, (1, s, k))
        if self.bias_walk:
            out += np.cumsum(rng.normal(0.0, self.bias_walk / np.sqrt(rate), shape), axis=0)
        return out


@dataclass(frozen=True)
class NoiseModel:
    """Noise for accelerometer (m/s²), gyroscope (rad/s) and magnetometer (µT).

    Parameters
    ----------
    acc, gyr, mag : ChannelNoise, optional
        Per-channel noise; the defaults are of the order of the Xsens MTx (module docstring).

    Examples
    --------
    >>> import numpy as np
    >>> from motionfusion.sensors.imu import ImuStream
    >>> from motionfusion.sensors.noise import NoiseModel
    >>> s = ImuStream(["a"], rate=100.0, gyr=np.zeros((5000, 1, 3)))
    >>> noisy = NoiseModel.none().apply(s, np.random.default_rng(0))
    >>> float(np.abs(noisy.gyr).max())
    0.0
    >>> noisy = NoiseModel().scaled(5).apply(s, np.random.default_rng(0))
    >>> bool(np.abs(noisy.gyr).mean() > 0)
    True
    """

    acc: ChannelNoise = ChannelNoise(0.002, 0.02, 0.001)
    gyr: ChannelNoise = ChannelNoise(0.05 * DEG, 0.5 * DEG, 0.02 * DEG)
    mag: ChannelNoise = ChannelNoise(0.05, 0.1, 0.01)

    @classmethod
    def none(cls) -> "NoiseModel":
        """A model that adds nothing (all parameters zero).

        Returns
        -------
        model : NoiseModel
        """
        z = ChannelNoise()
        return cls(z, z, z)

    def scaled(self, factor: float) -> "NoiseModel":
        """All parameters multiplied by ``factor`` (e.g. 5 for a cheap phone IMU).

        Parameters
        ----------
        factor : float
            Scale of density, bias and bias walk of every channel.

        Returns
        -------
        model : NoiseModel

        Examples
        --------
        >>> from motionfusion.sensors.noise import NoiseModel
        >>> NoiseModel().scaled(2.0).acc.density
        0.004
        """
        check_finite("noise scale (--noise)", factor)
        if factor < 0:
            raise ParameterError(f"noise scale (--noise): expected a factor ≥ 0 (0 = no noise, 1 = Xsens-MTx-like), "
                                 f"got {factor!r}")
        f = lambda c: ChannelNoise(c.density * factor, c.bias * factor, c.bias_walk * factor)  # noqa: E731
        return NoiseModel(f(self.acc), f(self.gyr), f(self.mag))

    def apply(self, stream: ImuStream, rng: np.random.Generator) -> ImuStream:
        """A copy of ``stream`` with noise added to acc, gyr and mag (the fields that exist).

        ``q`` and ``pos`` are unchanged; ``meta["noise"]`` records the parameters.

        Parameters
        ----------
        stream : ImuStream
            N samples of S sensors.
        rng : numpy.random.Generator
            Random source.

        Returns
        -------
        stream : ImuStream
        """
        kw = {}
        for k in ("acc", "gyr", "mag"):
            a = getattr(stream, k)
            if a is not None:
                kw[k] = a + getattr(self, k).sample(a.shape, stream.rate, rng)
        meta = dict(stream.meta)
        meta["noise"] = {k: vars(getattr(self, k)) for k in ("acc", "gyr", "mag")}
        return replace(stream, meta=meta, **kw)
