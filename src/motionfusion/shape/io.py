"""SHAPE.h5: the personal body model fitted by :mod:`motionfusion.shape` (thesis §5.2.3).

Layout (project container, root ``format_version`` as in :mod:`motionfusion.io.hdf5`)::

    /shape                 attrs: shape_format (1), n_shape (R), model (body model path),
                                  residual_mm, iterations, seconds, method, inputs (JSON list of
                                  what was fitted: files or "scan:<file>#front" …),
                                  meta (JSON: per-view facts, options)
        phi            (R,)      float64  raw PCA coefficients φ [m] (``BodyModel.shape(phi)``)
        poses          (K, C)    float64  χ_k, channels of ``BodyModel.skeleton(phi)`` [rad, m]
        channel_names  (C,)      str
        rest_vertices  (V, 3)    float32  M_φ of the FULL mesh in the standard pose [m]

Tracking reads ``phi`` (and may check ``n_shape`` against its body model); ``rest_vertices``
lets tools without the body model see the result.

Examples
--------
>>> import numpy as np, tempfile, os
>>> from motionfusion.shape.io import ShapeResult, write_shape, read_shape
>>> r = ShapeResult(phi=np.zeros(13), poses=np.zeros((2, 96)), channel_names=[f"c{i}" for i in range(96)],
...                 rest_vertices=np.zeros((4, 3)), inputs=["front.png", "back.png"])
>>> path = os.path.join(tempfile.mkdtemp(), "s.h5")
>>> write_shape(path, r)
>>> read_shape(path).poses.shape
(2, 96)
"""
from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import FormatError, ParameterError

__all__ = ["SHAPE_FORMAT", "ShapeResult", "write_shape", "read_shape", "is_shape_file", "load_shape_arg"]

SHAPE_FORMAT = 1


@dataclass
class ShapeResult:
    """A fitted body: shape φ (R,), one pose per view χ_k (K, C), the full rest mesh (V, 3).

    ``residual_mm`` is the RMS of the final energy's residuals (eq. 5.8 terms, mm);
    ``inputs`` names what was fitted (one entry per view); ``meta`` holds the rest (JSON-able).
    """

    phi: np.ndarray
    poses: np.ndarray
    channel_names: list
    rest_vertices: np.ndarray
    inputs: list = field(default_factory=list)
    residual_mm: float = float("nan")
    iterations: int = 0
    seconds: float = float("nan")
    method: str = ""
    model: str = ""
    meta: dict = field(default_factory=dict)

    @property
    def n_shape(self) -> int:
        return int(np.asarray(self.phi).size)

    @property
    def n_views(self) -> int:
        return int(np.asarray(self.poses).shape[0])

    def summary(self) -> dict:
        """Flat dict for the CLI table / JSON (φ rounded to 0.1 mm)."""
        return {"n_shape": self.n_shape, "views": self.n_views, "residual_mm": round(float(self.residual_mm), 3),
                "iterations": int(self.iterations), "seconds": round(float(self.seconds), 3), "method": self.method,
                "phi_mm": [round(float(v) * 1000.0, 1) for v in np.asarray(self.phi)],
                "inputs": list(self.inputs)}


def _json_default(o):
    if isinstance(o, np.ndarray):
        return o.tolist()
    if isinstance(o, (np.floating, np.integer, np.bool_)):
        return o.item()
    return str(o)


def write_shape(path, result: ShapeResult, *, force: bool = False) -> None:
    """Write ``result`` to ``path`` (atomic; an existing file needs ``force``).

    Parameters
    ----------
    path : str or Path
    result : ShapeResult
    force : bool
        Overwrite an existing file.
    """
    from ..io import hdf5

    phi = np.asarray(result.phi, dtype=float).reshape(-1)
    poses = np.atleast_2d(np.asarray(result.poses, dtype=float))
    if poses.shape[1] != len(result.channel_names):
        raise ParameterError(f"write_shape: poses have {poses.shape[1]} channels, {len(result.channel_names)} names")
    V = np.asarray(result.rest_vertices, dtype=np.float32)
    if V.ndim != 2 or V.shape[1] != 3:
        raise ParameterError(f"write_shape: rest_vertices must be (V, 3), got {V.shape}")
    with hdf5.create(path, force=force, sources=[str(s) for s in result.inputs]) as f:
        g = f.create_group("shape")
        g.attrs["shape_format"] = SHAPE_FORMAT
        g.attrs["n_shape"] = phi.size
        g.attrs["model"] = str(result.model)
        g.attrs["residual_mm"] = float(result.residual_mm)
        g.attrs["iterations"] = int(result.iterations)
        g.attrs["seconds"] = float(result.seconds)
        g.attrs["method"] = str(result.method)
        g.attrs["inputs"] = json.dumps([str(s) for s in result.inputs])
        g.attrs["meta"] = json.dumps(result.meta, default=_json_default)
        d = g.create_dataset("phi", data=phi)
        d.attrs["units"] = "m"
        d = g.create_dataset("poses", data=poses)
        d.attrs["units"] = "rad|m per channel (channel_names: .t* in m, .r* in rad)"
        g.create_dataset("channel_names", data=np.array(result.channel_names, dtype=object),
                         dtype=hdf5.STRING_DTYPE)
        d = g.create_dataset("rest_vertices", data=V, compression="gzip", shuffle=True)
        d.attrs["units"] = "m"
        d.attrs["mesh"] = "full"


def is_shape_file(path) -> bool:
    """True if ``path`` is an HDF5 file with a ``/shape`` group (never raises)."""
    try:
        import h5py

        p = Path(path)
        if not p.is_file():
            return False
        with h5py.File(p, "r") as f:
            return "shape" in f
    except (OSError, ValueError):
        return False


def read_shape(path) -> ShapeResult:
    """Read a SHAPE.h5 written by :func:`write_shape`.

    Raises
    ------
    FormatError
        Not an HDF5 container, no ``/shape`` group, a newer ``shape_format`` or missing datasets.
    """
    from ..io import hdf5

    with hdf5.open_checked(path, "shape") as f:
        g = f["shape"]
        v = int(g.attrs.get("shape_format", 0))
        if v < 1 or v > SHAPE_FORMAT:
            raise FormatError(path, f"/shape has shape_format {v}; this motionfusion reads 1..{SHAPE_FORMAT}")
        for k in ("phi", "poses", "channel_names", "rest_vertices"):
            if k not in g:
                raise FormatError(path, f"/shape has no '{k}' dataset")
        phi = np.asarray(g["phi"][()], dtype=float)
        if not np.all(np.isfinite(phi)):
            raise FormatError(path, "/shape/phi holds non-finite values")
        return ShapeResult(
            phi=phi, poses=np.asarray(g["poses"][()], dtype=float), channel_names=hdf5.read_strings(g["channel_names"]),
            rest_vertices=np.asarray(g["rest_vertices"][()], dtype=float),
            inputs=json.loads(g.attrs.get("inputs", "[]")), residual_mm=float(g.attrs.get("residual_mm", np.nan)),
            iterations=int(g.attrs.get("iterations", 0)), seconds=float(g.attrs.get("seconds", np.nan)),
            method=str(g.attrs.get("method", "")), model=str(g.attrs.get("model", "")),
            meta=json.loads(g.attrs.get("meta", "{}")))


def load_shape_arg(text, body) -> np.ndarray:
    """``--shape`` of the CLI: σ values (``"2,-1"``), a ``.npy`` φ, or a SHAPE.h5 from ``shape fit``.

    Parameters
    ----------
    text : str or None
        None/empty gives the mean body.
    body : BodyModel
        Its ``n_shape`` must match a SHAPE.h5's φ (a shorter φ is padded with zeros).

    Returns
    -------
    (R,) float φ in metres.

    Examples
    --------
    >>> from motionfusion.body import load
    >>> body = load()
    >>> bool(load_shape_arg("1", body)[0] == body.shape_std[0])
    True
    """
    from ..body.recording import parse_shape

    if text and (str(text).lower().endswith((".h5", ".hdf5")) or is_shape_file(text)):
        phi = read_shape(text).phi
        if phi.size > body.n_shape:
            if np.any(phi[body.n_shape:] != 0):
                raise ParameterError(f"--shape: {text} holds {phi.size} shape components, the body model is loaded "
                                     f"with {body.n_shape}; load it with n_shape={phi.size}")
            phi = phi[: body.n_shape]
        return np.concatenate([phi, np.zeros(body.n_shape - phi.size)])
    return parse_shape(text, body)
