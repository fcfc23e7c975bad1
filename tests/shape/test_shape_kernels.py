"""The shape fit's numba kernels against plain-Python twins and the body model's own Jacobians."""
import numpy as np
import pytest

from motionfusion.body import load
from motionfusion.shape._shape_kernels import PosedJacobianParams, posed_jacobian, posed_positions
from motionfusion.shape.fit import FIT_DOFS, _Rig


def twin_posed_jacobian(prm):
    """Plain-Python twin of :func:`posed_jacobian` (loops, no numba)."""
    rest, basis, si, sw, R, t, G, dof_bone, dof_rot, axes, piv, desc, subset = prm
    n, Rn, D = len(subset), basis.shape[2], len(dof_bone)
    X = np.zeros((n, 3))
    J = np.zeros((n, 3, Rn + D))
    for s, p in enumerate(subset):
        for k in range(si.shape[1]):
            w = sw[p, k]
            if w == 0:
                continue
            c = si[p, k]
            U = R[c] @ rest[p] + t[c]
            X[s] += w * U
            J[s, :, :Rn] += w * (R[c] @ basis[p] + G[c])
            for d in range(D):
                if desc[dof_bone[d], c]:
                    J[s, :, Rn + d] += w * (np.cross(axes[d], U - piv[d]) if dof_rot[d] else axes[d])
    return X, J


@pytest.fixture(scope="module")
def body():
    return load()


def _params(body, rng, n=60):
    rig = _Rig(body, "decimated", FIT_DOFS)
    phi = rng.normal(size=body.n_shape) * body.shape_std
    ch = rng.normal(scale=0.3, size=body.n_channels)
    fr = rig.frame(phi, ch)
    sub = np.sort(rng.choice(rig.mesh.n_vertices, n, replace=False))
    prm = PosedJacobianParams(fr["rest"], rig.basis, rig.si, rig.sw, fr["R"], fr["t"], fr["G"], rig.dof_bone,
                              rig.dof_rot, fr["axes"], fr["piv"], rig.desc, sub)
    return rig, phi, ch, fr, prm


def test_kernel_matches_twin_on_real_and_random_inputs(body):
    rng = np.random.default_rng(0)
    _, _, _, _, prm = _params(body, rng)
    X, J = posed_jacobian(prm)
    Xt, Jt = twin_posed_jacobian(prm)
    assert np.allclose(X, Xt, atol=1e-12) and np.allclose(J, Jt, atol=1e-12)
    # random (non-rigid) transforms and weights: the kernel is plain algebra, not body-specific
    P, B, Rn, D = 40, 5, 3, 4
    rnd = PosedJacobianParams(
        rng.normal(size=(P, 3)), rng.normal(size=(P, 3, Rn)), rng.integers(0, B, size=(P, 3)).astype(np.int32),
        rng.random((P, 3)), rng.normal(size=(B, 3, 3)), rng.normal(size=(B, 3)), rng.normal(size=(B, 3, Rn)),
        rng.integers(0, B, size=D).astype(np.int64), rng.random(D) > 0.5, rng.normal(size=(D, 3)),
        rng.normal(size=(D, 3)), rng.random((B, B)) > 0.5, np.arange(0, P, 3).astype(np.int64))
    X, J = posed_jacobian(rnd)
    Xt, Jt = twin_posed_jacobian(rnd)
    assert np.allclose(X, Xt, atol=1e-12) and np.allclose(J, Jt, atol=1e-12)
    Xp = posed_positions(rnd.rest, rnd.skin_index, rnd.skin_weight, rnd.R, rnd.t, rnd.subset)
    assert np.allclose(Xp, Xt, atol=1e-12)


def test_kernel_matches_body_model_jacobians(body):
    """Eq. 5.9-5.15: same vertices and derivatives as BodyModel.pose / jacobian_pose / jacobian_shape."""
    rng = np.random.default_rng(1)
    rig, phi, ch, fr, prm = _params(body, rng, n=200)
    X, J = posed_jacobian(prm)
    sub = prm.subset
    assert np.allclose(X, body.pose(phi, ch).vertices[sub], atol=1e-12)
    dv, _ = body.jacobian_pose(phi, ch, normals=False)
    ds, _ = body.jacobian_shape(phi, ch, normals=False)
    assert np.allclose(J[:, :, :body.n_shape], ds[sub], atol=1e-12)
    assert np.allclose(J[:, :, body.n_shape:], dv[sub][:, :, rig.chan], atol=1e-12)
    # and the finite difference of the posed vertices agrees with the analytic derivative
    h = 1e-6
    k = list(FIT_DOFS).index("lhumerus.ry")
    ch2 = ch.copy()
    ch2[rig.chan[k]] += h
    fd = (body.pose(phi, ch2).vertices[sub] - body.pose(phi, ch).vertices[sub]) / h
    assert np.abs(fd - J[:, :, body.n_shape + k]).max() < 1e-5


def test_fast_frame_matches_the_model(body):
    rng = np.random.default_rng(2)
    rig, phi, ch, fr, _ = _params(body, rng)
    _, _, _, R, t, q, p, axes, piv, sk = body._frame(phi, ch, "decimated")
    assert np.allclose(fr["R"], R, atol=1e-12) and np.allclose(fr["t"], t, atol=1e-12)
    assert np.allclose(fr["axes"], axes[rig.dof], atol=1e-12)
    rot = rig.dof_rot
    assert np.allclose(fr["piv"][rot], piv[rig.dof][rot], atol=1e-12)
