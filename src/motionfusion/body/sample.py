"""Random adult bodies drawn from anny, *not* projected onto the PCA shape space (test subjects).

``motionfusion body sample --seed S -o BODY.obj`` (needs the ``[body]`` extra: anny, torch).
A body is drawn exactly as the PCA's training bodies were (:mod:`motionfusion.body.build`):
all 11 anny phenotypes from anny's ``SimpleShapeDistribution`` (morphological age U(18, 65)
years, WHO-calibrated height/weight/muscle per age and gender) plus the 16 symmetric local
changes N(0, 0.25²) clipped to ±0.75 — but from its own torch seed, and the full anny mesh is
kept as it is: the PCA with R components cannot reproduce it exactly, as a real person.

Seeds
-----
The PCA was built from torch seed ``DEFAULTS["seed"]`` (20130, 2,000 bodies) and its held-out
set from 20131 (200 bodies). Those two seeds are refused here; any other seed draws one body
(``torch.manual_seed(S)`` then one draw), so ``--seed`` alone reproduces a body, and a sampled
body is never one of the PCA's training bodies.

The output is the full mesh (13,492 vertices, the order of ``BodyModel.full``) in the body
frame (metres, z up, facing +x, the anny → body transform stored in the model's metadata) in
the standard (A-)pose, as OBJ (or PLY), with the phenotypes as comments.

anny and torch are imported lazily inside :func:`make_model`; the rest of motionfusion never
needs them. anny builds its model cache on first use (``ANNY_CACHE_DIR``, about 2 min; no
network).
"""
from __future__ import annotations

import os
from dataclasses import dataclass, field

import numpy as np

from ..errors import ParameterError

__all__ = ["RESERVED_SEEDS", "SampledBody", "make_model", "sample_body", "write_mesh", "read_mesh"]


def _reserved():
    from .build import DEFAULTS

    return (int(DEFAULTS["seed"]), int(DEFAULTS["seed"]) + 1)


#: torch seeds of the PCA's training and held-out bodies (refused by :func:`sample_body`)
RESERVED_SEEDS = _reserved()


@dataclass
class SampledBody:
    """One anny body: full-mesh rest vertices (P, 3) [m] in the body frame and its parameters."""

    vertices: np.ndarray
    seed: int
    phenotypes: dict
    local_changes: dict
    meta: dict = field(default_factory=dict)

    @property
    def height(self) -> float:
        return float(np.ptp(self.vertices[:, 2]))

    @property
    def sex(self) -> str:
        """``"male"`` if anny's gender phenotype ≥ 0.5 (1 = male), else ``"female"``."""
        return "male" if self.phenotypes.get("gender", 0.0) >= 0.5 else "female"


_MODEL = {}


def make_model():
    """The anny model of the build (cached per process); needs the ``[body]`` extra."""
    if "m" not in _MODEL:
        from .build import _imports, make_anny_model

        _, torch = _imports()
        torch.set_num_threads(max(1, min(2, os.cpu_count() or 1)))
        model = make_anny_model()
        visible = np.unique(model.faces.numpy())
        _MODEL["m"] = (model, visible)
    return _MODEL["m"]


def sample_body(seed: int, *, body=None) -> SampledBody:
    """Draw one adult body from anny with torch seed ``seed``.

    Parameters
    ----------
    seed : int
        Any integer except :data:`RESERVED_SEEDS`.
    body : BodyModel, optional
        Supplies the anny → body frame transform (default: the bundled model).

    Returns
    -------
    SampledBody
    """
    seed = int(seed)
    if seed in RESERVED_SEEDS:
        raise ParameterError(f"seed {seed} is one of the PCA's own seeds {RESERVED_SEEDS}; pick another")
    from .build import DEFAULTS, LOCAL_CHANGES, Q_ANNY, _Bodies, sample_parameters

    if body is None:
        from .model import load

        body = load()
    model, visible = make_model()
    pheno, local = sample_parameters(model, 1, seed, DEFAULTS)
    X = _Bodies(model, visible)(pheno, local)[0]
    off = np.asarray(body.meta["anny_to_body"]["offset_m"], dtype=float)
    V = X @ Q_ANNY.T + off
    if V.shape[0] != body.full.n_vertices:
        raise RuntimeError(f"anny mesh has {V.shape[0]} vertices, the body model {body.full.n_vertices}")
    ph = {k: float(v) for k, v in zip(model.phenotype_labels, pheno[0])}
    lc = {k: float(v) for k, v in zip(LOCAL_CHANGES, local[0])}
    return SampledBody(V, seed, ph, lc, {"anny_version": getattr(__import__("anny"), "__version__", "?")})


def write_mesh(path, vertices, faces, *, comments=(), force: bool = False) -> None:
    """Write a triangle mesh as OBJ (``.obj``) or ASCII PLY (``.ply``), atomically."""
    from pathlib import Path

    from ..io.atomic import atomic_path

    path = Path(path)
    V = np.asarray(vertices, dtype=float)
    F = np.asarray(faces, dtype=np.int64)
    ext = path.suffix.lower()
    if ext not in (".obj", ".ply"):
        raise ParameterError(f"{path}: mesh output must be .obj or .ply")
    with atomic_path(path, force=force) as tmp:
        with open(tmp, "w") as fh:
            if ext == ".obj":
                for c in comments:
                    fh.write(f"# {c}\n")
                np.savetxt(fh, V, fmt="v %.6f %.6f %.6f")
                np.savetxt(fh, F + 1, fmt="f %d %d %d")
            else:
                fh.write("ply\nformat ascii 1.0\n")
                for c in comments:
                    fh.write(f"comment {c}\n")
                fh.write(f"element vertex {len(V)}\nproperty float x\nproperty float y\nproperty float z\n")
                fh.write(f"element face {len(F)}\nproperty list uchar int vertex_indices\nend_header\n")
                np.savetxt(fh, V, fmt="%.6f %.6f %.6f")
                np.savetxt(fh, np.c_[np.full(len(F), 3), F], fmt="%d %d %d %d")


def read_mesh(path) -> np.ndarray:
    """Vertices (P, 3) of an OBJ/PLY body mesh in file order (:func:`motionfusion.io.pointcloud.read_mesh_vertices`)."""
    from ..io.pointcloud import read_mesh_vertices

    return read_mesh_vertices(path)
