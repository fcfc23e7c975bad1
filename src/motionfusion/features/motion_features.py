"""Intuitive body-configuration features from inertial sensors (Helten 2013, §4.4, eq. 4.2–4.5).

Three feature *types* act on the sensors of an :class:`~motionfusion.sensors.imu.ImuStream`
(orientation ``q`` sensor → global, angular velocity ``gyr`` in the sensor frame). A sensor's
local X axis runs along its limb, pointing away from the body centre (thesis Fig. 4.4 (f),
``CONVENTIONS.md``), so ``q_s[e_x]`` is the limb direction in the global frame:

* inclination (eq. 4.2)
  ``φ_s = 1 − (2/π)·arccos⟨(0,0,1), q_s[(1,0,0)]⟩`` — +1 limb pointing up, −1 down, 0 horizontal;
* enclosed angle, same extremity (eq. 4.3)
  ``θ_{s,t} = 1 − (2/π)·arccos⟨q_s[(1,0,0)], q_t[(1,0,0)]⟩`` — +1 for a straight knee;
* enclosed angle, different extremities (eq. 4.4)
  ``ψ_{s,t} = 1 − (2/π)·arccos⟨q_s[(−1,0,0)], q_t[(1,0,0)]⟩`` — −1 for parallel thighs;
* longitudinal angular velocity (eq. 4.5)
  ``ω̃_s = (2/(3π))·|(ω_s)_x|`` — rad/s scaled so 1.5 turns/s ↦ 2.

All are dimensionless and lie roughly in [−1, 1] (ω̃ is ≥ 0 and exceeds 1 only beyond
0.75 turns/s), the normalization the real-valued motion templates rely on (§4.5).

Features of thesis Table 4.2 for the seven-sensor layout ``thesis-ch4`` (sensor names
``trunk, forearm_l, forearm_r, thigh_l, thigh_r, shank_l, shank_r``; the thesis numbers them
s1 trunk, s2/s3 lower legs, s4/s5 forearms, s6/s7 upper legs):

====  ===========================  ======================================
F1    φ(trunk)                     inclination of the lower spine
F2    φ(shank_l)                   inclination of the left lower leg
F3    φ(shank_r)                   inclination of the right lower leg
F4    φ(forearm_l)                 inclination of the left forearm
F5    φ(forearm_r)                 inclination of the right forearm
F6    θ(thigh_l, shank_l)          angle between left upper and lower leg
F7    θ(thigh_r, shank_r)          angle between right upper and lower leg
F8    ψ(thigh_l, thigh_r)          angle between the upper legs
F9    ω̃(trunk)                    rotation speed about the body's long axis
====  ===========================  ======================================

Feature sets (eq. 4.6–4.9): ``I5A3W`` = F1…F9, ``A3W`` = F6…F9, ``I5W`` = F1…F5, F9,
``I5A3`` = F1…F8. Other layouts use *user feature sets*, written as ``+``-separated terms
``phi(S)``, ``theta(S,T)``, ``psi(S,T)``, ``omega(S)`` with the stream's sensor names, or
thesis ids ``F1`` … ``F9``, e.g. ``"phi(hip)+phi(shank_l)+theta(thigh_l,shank_l)+omega(hip)"``.

Output is time first, ``(N, f)`` for N samples and f features (the thesis writes the feature
matrix f × K).
NaN: a NaN orientation (or angular velocity) gives NaN for every feature that uses that
sensor at that sample; nothing is filled in. Scalar products are clipped to [−1, 1] before
``arccos`` (unit vectors up to rounding).

References: Helten 2013, ch. 4 §4.4 (eq. 4.2–4.9, Table 4.2); Helten, Brock, Müller, Seidel,
"Classification of trampoline jumps using inertial sensors", Sports Engineering 14 (2011).
"""
from __future__ import annotations

import re
from dataclasses import dataclass

import numpy as np

from .. import rotations as rot
from ..sensors.imu import ImuStream
from ..errors import ParameterError, UnknownNameError

KINDS = ("phi", "theta", "psi", "omega")
_ARITY = {"phi": 1, "theta": 2, "psi": 2, "omega": 1}
_EX = np.array([1.0, 0.0, 0.0])
_EZ = np.array([0.0, 0.0, 1.0])


@dataclass(frozen=True)
class FeatureSpec:
    """One feature: a type applied to one or two named sensors.

    Parameters
    ----------
    kind : {"phi", "theta", "psi", "omega"}
        Feature type (eq. 4.2–4.5).
    sensors : tuple of str
        One sensor name (phi, omega) or two (theta, psi).
    name : str, optional
        Label; default the term ``kind(s[,t])``.

    Raises
    ------
    ParameterError
        For an unknown kind or the wrong number of sensors.

    Examples
    --------
    >>> from motionfusion.features.motion_features import FeatureSpec
    >>> f = FeatureSpec("theta", ("thigh_l", "shank_l"))
    >>> f.name, f.term
    ('theta(thigh_l,shank_l)', 'theta(thigh_l,shank_l)')
    """

    kind: str
    sensors: tuple
    name: str = ""

    def __post_init__(self):
        if self.kind not in KINDS:
            raise ParameterError(f"unknown feature type {self.kind!r}; expected one of {', '.join(KINDS)}")
        if len(self.sensors) != _ARITY[self.kind]:
            raise ParameterError(f"feature {self.kind} takes {_ARITY[self.kind]} sensor(s), got {list(self.sensors)}")
        if not self.name:
            object.__setattr__(self, "name", f"{self.kind}({','.join(self.sensors)})")

    @property
    def term(self) -> str:
        """The spec as a term of a user feature set, ``kind(s[,t])``."""
        return f"{self.kind}({','.join(self.sensors)})"


#: Table 4.2 on the ``thesis-ch4`` sensor names.
THESIS_FEATURES = {
    "F1": FeatureSpec("phi", ("trunk",), "F1"),
    "F2": FeatureSpec("phi", ("shank_l",), "F2"),
    "F3": FeatureSpec("phi", ("shank_r",), "F3"),
    "F4": FeatureSpec("phi", ("forearm_l",), "F4"),
    "F5": FeatureSpec("phi", ("forearm_r",), "F5"),
    "F6": FeatureSpec("theta", ("thigh_l", "shank_l"), "F6"),
    "F7": FeatureSpec("theta", ("thigh_r", "shank_r"), "F7"),
    "F8": FeatureSpec("psi", ("thigh_l", "thigh_r"), "F8"),
    "F9": FeatureSpec("omega", ("trunk",), "F9"),
}

#: The feature sets of eq. (4.6)–(4.9).
FEATURE_SETS = {
    "I5A3W": ("F1", "F2", "F3", "F4", "F5", "F6", "F7", "F8", "F9"),
    "A3W": ("F6", "F7", "F8", "F9"),
    "I5W": ("F1", "F2", "F3", "F4", "F5", "F9"),
    "I5A3": ("F1", "F2", "F3", "F4", "F5", "F6", "F7", "F8"),
}

_TERM = re.compile(r"^\s*(phi|theta|psi|omega)\s*\(\s*([^()]*?)\s*\)\s*$")


def parse_feature_set(spec) -> list[FeatureSpec]:
    """Resolve a feature set into its features.

    Parameters
    ----------
    spec : str or sequence
        A thesis name (``"I5A3W"`` …), a ``+``-separated string of terms
        (``"phi(trunk)+omega(trunk)"``, ``"F1+F9"``), or a list of :class:`FeatureSpec` / terms.

    Returns
    -------
    features : list of FeatureSpec
        In the given order.

    Raises
    ------
    ParameterError
        For an empty set, a malformed term, or a feature listed twice.

    Examples
    --------
    >>> from motionfusion.features.motion_features import parse_feature_set
    >>> [f.name for f in parse_feature_set("A3W")]
    ['F6', 'F7', 'F8', 'F9']
    >>> [f.term for f in parse_feature_set("phi(hip)+omega(hip)")]
    ['phi(hip)', 'omega(hip)']
    """
    if isinstance(spec, str):
        if spec in FEATURE_SETS:
            return [THESIS_FEATURES[f] for f in FEATURE_SETS[spec]]
        terms = [t for t in spec.split("+") if t.strip()]
    else:
        terms = list(spec)
    if not terms:
        raise ParameterError("empty feature set")
    out = []
    for t in terms:
        if isinstance(t, FeatureSpec):
            out.append(t)
            continue
        t = str(t).strip()
        if t in THESIS_FEATURES:
            out.append(THESIS_FEATURES[t])
            continue
        m = _TERM.match(t)
        if not m:
            raise ParameterError(f"bad feature term {t!r}: expected a feature set ({', '.join(FEATURE_SETS)}), "
                             f"F1…F9, or phi(S) / theta(S,T) / psi(S,T) / omega(S)")
        sensors = tuple(s.strip() for s in m.group(2).split(",") if s.strip())
        out.append(FeatureSpec(m.group(1), sensors))
    names = [f.name for f in out]
    if len(set(names)) != len(names):
        raise ParameterError(f"feature set lists a feature twice: {names}")
    return out


def feature_set_name(spec) -> str:
    """A canonical string for a feature set (the thesis name where it is one).

    Parameters
    ----------
    spec : str or sequence
        Anything :func:`parse_feature_set` takes.

    Returns
    -------
    name : str
        ``"I5A3W"`` etc., else the ``+``-joined ids / terms.

    Examples
    --------
    >>> from motionfusion.features.motion_features import feature_set_name
    >>> feature_set_name("F6+F7+F8+F9"), feature_set_name("F1+phi(hip)")
    ('A3W', 'F1+phi(hip)')
    """
    if isinstance(spec, str) and spec in FEATURE_SETS:
        return spec
    feats = parse_feature_set(spec)
    for k, ids in FEATURE_SETS.items():
        if [f.name for f in feats] == list(ids):
            return k
    return "+".join(f.name if f.name in THESIS_FEATURES else f.term for f in feats)


def _angle_feature(c) -> np.ndarray:
    return 1.0 - (2.0 / np.pi) * np.arccos(np.clip(c, -1.0, 1.0))


def limb_directions(q) -> np.ndarray:
    """Each sensor's X axis q_s[(1,0,0)] (the limb direction) in the global frame.

    Parameters
    ----------
    q : array_like, shape (..., 4)
        Sensor orientations, sensor → global.

    Returns
    -------
    x : ndarray, shape (..., 3)
        Unit vectors.

    Examples
    --------
    >>> import numpy as np
    >>> from motionfusion import rotations as R
    >>> from motionfusion.features.motion_features import limb_directions
    >>> np.round(limb_directions(R.from_axis_angle([0, 0, 1], np.pi / 2)), 6).tolist()
    [0.0, 1.0, 0.0]
    """
    return rot.rotate(q, _EX)


def inclination(q) -> np.ndarray:
    """Inclination φ_s (eq. 4.2): +1 limb pointing up, −1 down, 0 horizontal.

    Parameters
    ----------
    q : array_like, shape (..., 4)
        Sensor orientations, sensor → global.

    Returns
    -------
    phi : ndarray, shape (...)
        In [−1, 1].

    Examples
    --------
    >>> import numpy as np
    >>> from motionfusion import rotations as R
    >>> from motionfusion.features.motion_features import inclination
    >>> q = R.from_axis_angle([0, 1, 0], [0.0, -np.pi / 4, np.pi / 2])  # level, 45° up, down
    >>> np.round(inclination(q), 6).tolist()
    [0.0, 0.5, -1.0]
    """
    return _angle_feature(limb_directions(q) @ _EZ)


def enclosed_angle(q_s, q_t) -> np.ndarray:
    """Enclosed angle θ_{s,t} (eq. 4.3) between the X axes of two sensors on the same extremity.

    Parameters
    ----------
    q_s, q_t : array_like, shape (..., 4)
        Orientations of the two sensors, sensor → global.

    Returns
    -------
    theta : ndarray, shape (...)
        +1 for parallel X axes (a straight knee), 0 at a right angle, −1 antiparallel.

    Examples
    --------
    >>> import numpy as np
    >>> from motionfusion import rotations as R
    >>> from motionfusion.features.motion_features import enclosed_angle
    >>> q_knee = R.from_axis_angle([0, 1, 0], np.pi / 2)
    >>> round(float(enclosed_angle(R.identity(), R.identity())), 6), round(float(enclosed_angle(R.identity(), q_knee)), 6)
    (1.0, 0.0)
    """
    return _angle_feature(np.sum(limb_directions(q_s) * limb_directions(q_t), axis=-1))


def enclosed_angle_opposite(q_s, q_t) -> np.ndarray:
    """Enclosed angle ψ_{s,t} (eq. 4.4) between −X of sensor s and X of sensor t (different extremities).

    Parameters
    ----------
    q_s, q_t : array_like, shape (..., 4)
        Orientations of the two sensors, sensor → global.

    Returns
    -------
    psi : ndarray, shape (...)
        −1 for parallel X axes (parallel thighs).

    Examples
    --------
    >>> from motionfusion import rotations as R
    >>> from motionfusion.features.motion_features import enclosed_angle_opposite
    >>> float(enclosed_angle_opposite(R.identity(), R.identity()))
    -1.0
    """
    return _angle_feature(-np.sum(limb_directions(q_s) * limb_directions(q_t), axis=-1))


def longitudinal_rate(gyr) -> np.ndarray:
    """Longitudinal angular velocity ω̃_s (eq. 4.5): ``(2/(3π))·|ω_x|``.

    Parameters
    ----------
    gyr : array_like, shape (..., 3)
        Angular velocities in rad/s, sensor frame.

    Returns
    -------
    omega : ndarray, shape (...)
        ≥ 0; 1.5 turns/s gives 2.

    Examples
    --------
    >>> import numpy as np
    >>> from motionfusion.features.motion_features import longitudinal_rate
    >>> round(float(longitudinal_rate([-3 * np.pi, 5.0, 0.0])), 6)
    2.0
    """
    return (2.0 / (3.0 * np.pi)) * np.abs(np.asarray(gyr, dtype=float)[..., 0])


def _sensor(stream: ImuStream, name: str, fspec: FeatureSpec) -> int:
    if name not in stream.names:
        raise UnknownNameError(f"feature {fspec.name} needs sensor {name!r}; the stream has {', '.join(stream.names)}")
    return stream.names.index(name)


def compute_features(stream: ImuStream, *, features="I5A3W") -> np.ndarray:
    """The feature matrix F(D) of a stream, time first.

    φ, θ, ψ need ``stream.q``, ω̃ needs ``stream.gyr``.

    Parameters
    ----------
    stream : ImuStream
        N samples of the sensors the features name.
    features : str or sequence, optional
        Anything :func:`parse_feature_set` takes (default ``"I5A3W"``).

    Returns
    -------
    F : ndarray, shape (N, f)
        float64, one column per feature; NaN where an input is NaN.

    Raises
    ------
    UnknownNameError
        If a feature names a sensor the stream lacks.
    ParameterError
        If the stream lacks ``q`` or ``gyr`` for a feature that needs it.

    Examples
    --------
    >>> import numpy as np
    >>> from motionfusion import rotations as R
    >>> from motionfusion.sensors.imu import ImuStream
    >>> from motionfusion.features.motion_features import compute_features
    >>> q = np.stack([R.identity((2,)), R.from_axis_angle([0, 1, 0], [np.pi / 2] * 2)], axis=1)
    >>> gyr = np.tile([[np.pi, 0.0, 0.0], [0.0, 0.0, 0.0]], (2, 1, 1))
    >>> s = ImuStream(["hip", "shank"], rate=100.0, q=q, gyr=gyr)
    >>> np.round(compute_features(s, features="phi(shank)+theta(hip,shank)+omega(hip)"), 6).tolist()
    [[-1.0, 0.0, 0.666667], [-1.0, 0.0, 0.666667]]
    """
    feats = parse_feature_set(features)
    out = np.empty((stream.n_samples, len(feats)))
    for j, f in enumerate(feats):
        idx = [_sensor(stream, s, f) for s in f.sensors]
        if f.kind == "omega":
            if stream.gyr is None:
                raise ParameterError(f"feature {f.name} (omega) needs angular velocities (stream.gyr is missing)")
            out[:, j] = longitudinal_rate(stream.gyr[:, idx[0]])
            continue
        if stream.q is None:
            raise ParameterError(f"feature {f.name} ({f.kind}) needs sensor orientations (stream.q is missing; "
                             "estimate them with motionfusion.sensors.orientation)")
        if f.kind == "phi":
            out[:, j] = inclination(stream.q[:, idx[0]])
        elif f.kind == "theta":
            out[:, j] = enclosed_angle(stream.q[:, idx[0]], stream.q[:, idx[1]])
        else:
            out[:, j] = enclosed_angle_opposite(stream.q[:, idx[0]], stream.q[:, idx[1]])
    return out


def feature_names(features) -> list[str]:
    """Row labels for figures and files (``F1`` … for thesis features, terms otherwise).

    Parameters
    ----------
    features : str or sequence
        Anything :func:`parse_feature_set` takes.

    Returns
    -------
    names : list of str

    Examples
    --------
    >>> from motionfusion.features.motion_features import feature_names
    >>> feature_names("F1+omega(hip)")
    ['F1', 'omega(hip)']
    """
    return [f.name for f in parse_feature_set(features)]


def feature_kinds(features) -> list[str]:
    """The type of each feature of a set.

    Parameters
    ----------
    features : str or sequence
        Anything :func:`parse_feature_set` takes.

    Returns
    -------
    kinds : list of str
        ``"phi"``, ``"theta"``, ``"psi"`` or ``"omega"`` per feature.

    Examples
    --------
    >>> from motionfusion.features.motion_features import feature_kinds
    >>> feature_kinds("A3W")
    ['theta', 'theta', 'psi', 'omega']
    """
    return [f.kind for f in parse_feature_set(features)]


def required_sensors(features) -> list[str]:
    """Sensor names a feature set reads, in first-use order.

    Parameters
    ----------
    features : str or sequence
        Anything :func:`parse_feature_set` takes.

    Returns
    -------
    names : list of str

    Examples
    --------
    >>> from motionfusion.features.motion_features import required_sensors
    >>> required_sensors("A3W")
    ['thigh_l', 'shank_l', 'thigh_r', 'shank_r', 'trunk']
    """
    out: list[str] = []
    for f in parse_feature_set(features):
        for s in f.sensors:
            if s not in out:
                out.append(s)
    return out
