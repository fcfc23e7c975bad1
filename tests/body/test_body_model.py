"""Body model: loading, shape space, joint regressor, LBS (with its plain-Python twin), derivatives
against finite differences, body parts, decimated mesh, and posing with a real HDM05 motion."""
from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

from motionfusion import rotations as rot
from motionfusion.body import PART_NAMES, BodyModel, retarget, retarget_world, skin_normals, skin_vertices
from motionfusion.body.model import DEFAULT_PATH
from motionfusion.datasets import bundled
from motionfusion.motion import Motion


@pytest.fixture(scope="module")
def body():
    return BodyModel.load()


@pytest.fixture(scope="module")
def kick():
    from motionfusion.io.asf_amc import read_amc, read_asf

    sk = read_asf(bundled("hdm05", "asf", "HDM_bd.asf.gz"))
    return read_amc(bundled("hdm05", "amc", "HDM_bd_kickLFront1Reps_001_120.amc.gz"), sk)


def _phi(body, seed=0, scale=0.7):
    return np.random.default_rng(seed).normal(size=body.n_shape) * body.shape_std * scale


def _pose(body, seed=1, scale=0.35):
    ch = np.random.default_rng(seed).normal(scale=scale, size=body.n_channels)
    ch[:3] = [0.3, -0.2, 0.1]
    return ch


# ---------------------------------------------------------------------------- plain-Python twins
def lbs_reference(rest, idx, w, R, t):
    out = np.zeros((R.shape[0], rest.shape[0], 3))
    for n in range(R.shape[0]):
        for p in range(rest.shape[0]):
            acc = np.zeros(3)
            for k in range(idx.shape[1]):
                b = idx[p, k]
                acc += w[p, k] * (R[n, b] @ rest[p] + t[n, b])
            out[n, p] = acc
    return out


def lbs_normals_reference(nrm, idx, w, R):
    out = np.zeros((R.shape[0], nrm.shape[0], 3))
    for n in range(R.shape[0]):
        for p in range(nrm.shape[0]):
            acc = np.zeros(3)
            for k in range(idx.shape[1]):
                acc += w[p, k] * (R[n, idx[p, k]] @ nrm[p])
            out[n, p] = acc / np.linalg.norm(acc)
    return out


# ---------------------------------------------------------------------------- loading
def test_load_with_numpy_only_and_sizes(body):
    assert DEFAULT_PATH.is_file() and DEFAULT_PATH.stat().st_size < 8e6
    assert body.n_shape == 13 and body.n_shape_max >= 30
    assert body.n_bones == 31 and body.bone_names[0] == "root"
    assert body.full.n_vertices == 13492 and 4000 < body.decimated.n_vertices < 9000
    for m in (body.full, body.decimated):
        assert m.faces.max() < m.n_vertices and m.basis.shape == (m.n_vertices, 3, 13)
        np.testing.assert_allclose(m.skin_weight.sum(1), 1.0, atol=1e-5)
    assert BodyModel.load(n_shape=5).shape(np.ones(5)).shape == body.decimated.mean.shape
    with pytest.raises(ValueError):
        BodyModel.load(n_shape=body.n_shape_max + 1)
    with pytest.raises(ValueError):
        body.shape(np.zeros(12))
    code = "import sys, motionfusion.body as b; b.load(); sys.exit(int('torch' in sys.modules or 'anny' in sys.modules))"
    assert subprocess.run([sys.executable, "-c", code]).returncode == 0, "runtime imported torch or anny"


def test_format_version_checked(body):
    with np.load(DEFAULT_PATH) as z:
        arrays = {k: z[k] for k in z.files}
    arrays["format_version"] = np.array(99)
    with pytest.raises(ValueError, match="format_version"):
        BodyModel(arrays)


# ---------------------------------------------------------------------------- shape space
def test_shape_is_linear_in_phi(body):
    a, b = _phi(body, 1), _phi(body, 2)
    for mesh in ("full", "decimated"):
        M0 = body.shape(None, mesh=mesh)
        lhs = body.shape(2.0 * a - 0.5 * b, mesh=mesh) - M0
        rhs = 2.0 * (body.shape(a, mesh=mesh) - M0) - 0.5 * (body.shape(b, mesh=mesh) - M0)
        np.testing.assert_allclose(lhs, rhs, atol=1e-9)
        assert np.abs(body.shape(a, mesh=mesh) - M0).max() > 0.01  # φ really changes the body
    # Φ holds unit eigenvectors over the stacked rows (visible + hidden), mutually orthogonal
    with np.load(DEFAULT_PATH) as z:
        Phi = z["basis"].astype(float).reshape(-1, z["basis"].shape[2])
    np.testing.assert_allclose(Phi.T @ Phi, np.eye(Phi.shape[1]), atol=1e-4)


def test_joints_follow_shape_via_regressor(body):
    with np.load(DEFAULT_PATH) as z:
        mean, basis = z["mean"].astype(float), z["basis"].astype(float)[:, :, :13]
    J = body.joint_regressor
    np.testing.assert_allclose(np.asarray(J.sum(1)).ravel(), 1.0, atol=1e-12)  # affine: joints move with the mesh
    B = body.n_bones
    for seed in range(3):
        phi = _phi(body, seed, scale=2.0)
        Mall = mean + basis @ phi
        np.testing.assert_allclose(body.joints(phi), (J @ Mall)[:B], atol=1e-9)
        np.testing.assert_allclose(body.bone_tails(phi), (J @ Mall)[B:], atol=1e-9)
        # every joint stays inside the shaped body: a surface vertex within 12 cm
        V = body.shape(phi, mesh="full")
        d = np.linalg.norm(V[None] - body.joints(phi)[:, None], axis=2).min(1)
        assert d.max() < 0.12, d.max()
    # a tall body has its head joint higher and its ankles lower than the mean
    tall = np.zeros(body.n_shape)
    k = np.argmax([np.ptp(body.shape(np.eye(body.n_shape)[i] * body.shape_std[i], mesh="full")[:, 2])
                   for i in range(body.n_shape)])
    tall[k] = 2 * body.shape_std[k]
    h0, h1 = body.joints(None), body.joints(tall)
    height = lambda phi: np.ptp(body.shape(phi, mesh="full")[:, 2])  # noqa: E731
    assert height(tall) != pytest.approx(height(None), abs=0.02)
    assert np.abs(h1 - h0).max() > 0.01
    # the skeleton of φ is built from those joints
    sk = body.skeleton(tall)
    q, p = sk.forward_kinematics(sk.zero_pose())
    np.testing.assert_allclose(p[0], h1, atol=1e-12)


# ---------------------------------------------------------------------------- skinning
def test_rest_pose_returns_shaped_mesh(body):
    phi = _phi(body, 3)
    for mesh in ("full", "decimated"):
        pb = body.pose(phi, np.zeros(body.n_channels), mesh=mesh, normals=True)
        np.testing.assert_allclose(pb.vertices, body.shape(phi, mesh=mesh), atol=1e-12)
        np.testing.assert_allclose(pb.normals, body.rest_normals(phi, mesh=mesh), atol=1e-12)
        np.testing.assert_allclose(pb.joint_positions, body.joints(phi), atol=1e-12)


def test_lbs_kernel_matches_python_twin(body):
    rng = np.random.default_rng(4)
    # random inputs
    P, B, K, N = 60, 7, 4, 2
    rest = rng.normal(size=(P, 3))
    idx = rng.integers(0, B, size=(P, K)).astype(np.int32)
    w = rng.random((P, K))
    w[:, -1] = 0.0
    w /= w.sum(1, keepdims=True)
    R = rot.to_matrix(rot.from_rotvec(rng.normal(size=(N, B, 3))))
    t = rng.normal(size=(N, B, 3))
    np.testing.assert_allclose(skin_vertices(rest, idx, w, R, t), lbs_reference(rest, idx, w, R, t), atol=1e-12)
    nr = rng.normal(size=(P, 3))
    np.testing.assert_allclose(skin_normals(nr, idx, w, R), lbs_normals_reference(nr, idx, w, R), atol=1e-12)
    # real inputs: the decimated body in a random pose, every 7th vertex
    m = body.decimated
    phi, ch = _phi(body, 5), _pose(body, 6)
    R, t, _, _ = body.bone_transforms(phi, ch)
    sel = np.arange(0, m.n_vertices, 7)
    V = body.shape(phi)
    ref = lbs_reference(V[sel], m.skin_index[sel], m.skin_weight[sel], R, t)
    np.testing.assert_allclose(body.pose(phi, ch).vertices[sel], ref[0], atol=1e-12)
    nref = lbs_normals_reference(body.rest_normals(phi)[sel], m.skin_index[sel], m.skin_weight[sel], R)
    np.testing.assert_allclose(body.pose(phi, ch, normals=True).normals[sel], nref[0], atol=1e-12)


def test_pose_world_equals_channels(body):
    phi, ch = _phi(body, 7), _pose(body, 8)
    a = body.pose(phi, ch, normals=True)
    b = body.pose_world(phi, a.bone_rotations, a.joint_positions[0], normals=True)
    np.testing.assert_allclose(b.vertices, a.vertices, atol=1e-10)
    np.testing.assert_allclose(b.normals, a.normals, atol=1e-10)
    ch2 = body.channels_from_world(phi, a.bone_rotations, a.joint_positions[0])[0]
    np.testing.assert_allclose(body.pose(phi, ch2).vertices, a.vertices, atol=1e-10)
    many = body.pose(phi, np.stack([ch, ch2, np.zeros_like(ch)]))
    assert many.vertices.shape == (3, body.decimated.n_vertices, 3)
    np.testing.assert_allclose(many.vertices[2], body.shape(phi), atol=1e-12)


# ---------------------------------------------------------------------------- derivatives
def _fd(f, x, eps):
    cols = []
    for i in range(x.size):
        e = np.zeros_like(x)
        e[i] = eps
        cols.append((f(x + e) - f(x - e)) / (2 * eps))
    return np.stack(cols, axis=-1)


def test_shape_jacobian_matches_finite_differences(body):
    phi, ch = _phi(body, 9), _pose(body, 10)
    dV, dN = body.jacobian_shape(phi, ch)
    fV = _fd(lambda p: body.pose(p, ch).vertices, phi, 1e-3)
    fN = _fd(lambda p: body.pose(p, ch, normals=True).normals, phi, 1e-3)
    assert np.abs(dV).max() > 1e-3
    np.testing.assert_allclose(dV, fV, atol=1e-7 * np.abs(fV).max() + 1e-9)
    np.testing.assert_allclose(dN, fN, atol=2e-5 * np.abs(fN).max())
    # dropping the joint term (thesis eq. 5.11 alone) is measurably different: the term matters
    m = body.decimated
    W = m.dense_weights(body.n_bones)
    R = body.bone_transforms(phi, ch)[0][0]
    thesis = np.einsum("pb,bij,pjr->pir", W, R, m.basis)
    assert np.abs(thesis - fV).max() > 10 * np.abs(dV - fV).max()


def test_pose_jacobian_matches_finite_differences(body):
    phi, ch = _phi(body, 11), _pose(body, 12)
    dV, dN = body.jacobian_pose(phi, ch)
    fV = _fd(lambda c: body.pose(phi, c).vertices, ch, 1e-6)
    fN = _fd(lambda c: body.pose(phi, c, normals=True).normals, ch, 1e-6)
    np.testing.assert_allclose(dV, fV, atol=1e-6)
    np.testing.assert_allclose(dN, fN, atol=1e-5)
    # translation channels move every vertex by the axis; a knee channel leaves the head alone
    np.testing.assert_allclose(dV[:, :, 0], np.broadcast_to([1.0, 0, 0], dV[:, :, 0].shape), atol=1e-12)
    head = body.decimated.part_vertices("body")
    knee = body.channel_names.index("ltibia.rx")
    top = head[np.argsort(body.shape(phi)[head, 2])[-50:]]
    assert np.abs(dV[top, :, knee]).max() == 0.0 and np.abs(dV[:, :, knee]).max() > 0.1
    full_dV, _ = body.jacobian_pose(phi, ch, mesh="full", normals=False)
    assert full_dV.shape == (body.full.n_vertices, 3, body.n_channels)


# ---------------------------------------------------------------------------- parts and meshes
def test_body_parts_cover_mesh_and_are_symmetric(body):
    for m in (body.full, body.decimated):
        assert m.parts.shape == (m.n_vertices,) and set(np.unique(m.parts)) == set(range(len(PART_NAMES)))
        n = {p: m.part_vertices(p).size for p in PART_NAMES}
        assert sum(n.values()) == m.n_vertices
        for a, b in (("larm", "rarm"), ("lleg", "rleg")):
            assert abs(n[a] - n[b]) <= 0.03 * max(n[a], n[b]), n
            assert n[a] > 0.04 * m.n_vertices
        # left parts lie on the body's left (+y), arms reach further out than legs
        y = m.mean[:, 1]
        assert y[m.part_vertices("larm")].min() > 0.05 and y[m.part_vertices("rarm")].max() < -0.05
        assert y[m.part_vertices("lleg")].mean() > 0 > y[m.part_vertices("rleg")].mean()
        assert m.mean[m.part_vertices("lleg"), 2].max() < m.mean[m.part_vertices("body"), 2].max()


def test_decimated_mesh_consistent_with_full(body):
    Bm = body.barycentric_map
    assert Bm.shape == (body.decimated.n_vertices, body.full.n_vertices)
    np.testing.assert_allclose(np.asarray(Bm.sum(1)).ravel(), 1.0, atol=1e-6)
    assert Bm.data.min() >= 0
    phi = _phi(body, 13, scale=1.5)
    np.testing.assert_allclose(body.shape(phi, mesh="decimated"), Bm @ body.shape(phi, mesh="full"), atol=1e-9)
    np.testing.assert_allclose(body.decimated.dense_weights(31), Bm @ body.full.dense_weights(31), atol=1e-6)
    ch = _pose(body, 14, scale=0.25)
    full = body.pose(phi, ch, mesh="full").vertices
    dec = body.pose(phi, ch, mesh="decimated").vertices
    gap = np.linalg.norm(dec - Bm @ full, axis=1)
    assert gap.max() < 0.02 and np.median(gap) < 1e-3, (gap.max(), np.median(gap))
    # same surface: total area within 2 %, both closed and consistently oriented
    for m in (body.full, body.decimated):
        e = np.concatenate([m.faces[:, [0, 1]], m.faces[:, [1, 2]], m.faces[:, [2, 0]]])
        assert np.unique(e, axis=0).shape[0] == e.shape[0]  # no directed edge twice
    area = lambda V, F: 0.5 * np.linalg.norm(np.cross(V[F[:, 1]] - V[F[:, 0]], V[F[:, 2]] - V[F[:, 0]]), axis=1).sum()  # noqa: E731
    a_full, a_dec = area(body.full.mean, body.full.faces), area(body.decimated.mean, body.decimated.faces)
    assert abs(a_dec - a_full) < 0.02 * a_full


# ---------------------------------------------------------------------------- real motion
def test_pose_with_hdm05_frame(body, kick):
    phi = _phi(body, 15)
    mb = retarget(kick, body, phi)
    assert mb.skeleton.n_channels == body.n_channels and mb.n_frames == kick.n_frames
    f = 60
    pb = body.pose(phi, mb.channels[f], mesh="full")
    h = body.joints(phi)
    par = body.parents
    rest_len = np.linalg.norm(h[1:] - h[par[1:]], axis=1)
    posed_len = np.linalg.norm(pb.joint_positions[1:] - pb.joint_positions[par[1:]], axis=1)
    np.testing.assert_allclose(posed_len, rest_len, atol=1e-9)
    # the mesh follows the skeleton: rigidly bound vertices keep their distance to their joint
    m = body.full
    rigid = np.nonzero(m.skin_weight[:, 1] == 0)[0]  # one bone only
    assert rigid.size > 1000
    b = m.skin_index[rigid, 0]
    V0 = body.shape(phi, mesh="full")
    np.testing.assert_allclose(np.linalg.norm(pb.vertices[rigid] - pb.joint_positions[b], axis=1),
                               np.linalg.norm(V0[rigid] - h[b], axis=1), atol=1e-9)
    # feet below the head, on the floor, and the body where the actor is
    V = pb.vertices
    head = V[body.full.parts == PART_NAMES.index("body")][:, 2].max()
    feet = [body.bone_index(n) for n in ("lfoot", "rfoot")]
    assert pb.joint_positions[feet, 2].max() < head - 0.3
    assert -0.05 < V[:, 2].min() < 0.1
    src_root = kick.joint_positions()[f, 0]
    assert np.linalg.norm(pb.joint_positions[0, :2] - src_root[:2]) < 0.3
    # every body bone points where its source bone points (the left femur, say)
    q, _ = retarget_world(kick, body, phi)
    d_body = rot.rotate(q[f, body.bone_index("lfemur")], body.bone_tails(phi)[2] - h[2])
    qs, ps = kick.forward_kinematics()
    d_src = kick.tip_positions()[f, kick.skeleton.index("lfemur")] - ps[f, kick.skeleton.index("lfemur")]
    cosang = d_body @ d_src / np.linalg.norm(d_body) / np.linalg.norm(d_src)
    assert cosang > 1 - 1e-9


def test_source_rest_pose_gives_t_pose(body, kick):
    sk = kick.skeleton
    q, r = retarget_world(Motion(sk, sk.zero_pose(1), 120.0), body, ground=False)
    p = body.pose_world(None, q[0], r[0]).joint_positions
    for side, sign in (("l", 1), ("r", -1)):
        arm = p[body.bone_index(side + "radius")] - p[body.bone_index(side + "humerus")]
        assert sign * arm[1] > 0.2 and abs(arm[2]) < 0.02  # horizontal, sideways: the ASF T-pose
    # at the body's own rest the arms hang down (A-pose)
    h = body.joints(None)
    assert (h[body.bone_index("lradius")] - h[body.bone_index("lhumerus")])[2] < -0.15
