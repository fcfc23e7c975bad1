"""Scalar quaternion and forward-kinematics arithmetic for the numba kernels of every room (private).

The rooms' kernels (``_skeleton_kernels``, ``sensors._orientation_kernels``,
``tracking._tracking_kernels``, ``reconstruction._reconstruction_kernels``, and for the rigid
transforms ``body._skinning_kernels`` and ``shape._shape_kernels``) call these instead of writing
the products out again. Conventions are those of :mod:`motionfusion.rotations`:
quaternions (w, x, y, z), passed and returned as four scalars so that nothing is allocated;
``qmul(a, b)`` applies b first; ``qrot(q, v)`` is q[v].

* :func:`qmul`, :func:`qconj`, :func:`qnormalize` — product, conjugate (the inverse of a unit
  quaternion), unit norm;
* :func:`qrot` — q[v] = v + 2w(u×v) + 2u×(u×v) (u the vector part), 15 multiplications;
* :func:`qaxis_angle` — rotation by an angle about a unit axis; :func:`qexp` — rotation vector →
  quaternion (series for small angles);
* :func:`qmatrix` — the 3 × 3 rotation matrix, row by row;
* :func:`mat_apply`, :func:`rigid_apply`, :func:`cross` — R_b v and R_b v + t_b for bone b of
  stacked skinning transforms (linear blend skinning and its Jacobians), a × b;
  :func:`skin_point` — the weighted blend of one vertex (or normal) over its bones;
* :func:`fk_pose_into` — forward kinematics of one pose of a chain (parents first, a joint
  ``(q_b, r_b)`` followed by its DOFs in product order, as :class:`motionfusion.skeleton.Skeleton`),
  optionally with every DOF's world axis and pivot; :func:`fk_axes` allocates its outputs.

Why our own and not a library: these run inside other numba kernels, one scalar at a time
(numpy-quaternion and scipy's Rotation work on arrays from Python and cannot be called there).

Every helper but :func:`fk_axes` is ``inline="always"``: numba pastes it into the calling kernel
before type inference, so the caller's options apply (``fastmath``, ``error_model``) and the
compiled code is the one a copy written in the caller gave — same operations in the same order,
same results to the bit, same speed (a real call would pass the arrays of :func:`fk_pose_into` as
structs). One change of order came with the merge: the skeleton's FK composed a bone's local
transform first, q_p ∘ (q_b ∘ dofs), while :func:`fk_pose_into` composes from the parent on,
(q_p ∘ q_b) ∘ dofs, as the trackers' FK did — equal in exact arithmetic, ≤ 4e-15 apart in floating
point on random chains.

Caching: numba's on-disk cache of a kernel is keyed to the kernel's own file only, so after
editing this module delete the stale caches (``find src -name '*.nbi' -delete``) or the rooms'
kernels keep the old code until their own file changes. The plain-Python twins are in
``tests/test_quat_kernels.py`` (against :mod:`motionfusion.rotations`).
"""
from __future__ import annotations

import math

import numba
import numpy as np


@numba.njit(inline="always")
def qmul(aw, ax, ay, az, bw, bx, by, bz):
    """a ∘ b (b applied first)."""
    return (aw * bw - ax * bx - ay * by - az * bz,
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw)


@numba.njit(inline="always")
def qconj(w, x, y, z):
    """q̄ (the inverse of a unit quaternion)."""
    return w, -x, -y, -z


@numba.njit(inline="always")
def qnormalize(w, x, y, z):
    """q / |q| (NaN for the zero quaternion)."""
    n = math.sqrt(w * w + x * x + y * y + z * z)
    return w / n, x / n, y / n, z / n


@numba.njit(inline="always")
def qrot(qw, qx, qy, qz, vx, vy, vz):
    """q[v] = v + 2w(u×v) + 2u×(u×v) for a unit q = (w, u)."""
    tx = 2.0 * (qy * vz - qz * vy)
    ty = 2.0 * (qz * vx - qx * vz)
    tz = 2.0 * (qx * vy - qy * vx)
    return (vx + qw * tx + (qy * tz - qz * ty),
            vy + qw * ty + (qz * tx - qx * tz),
            vz + qw * tz + (qx * ty - qy * tx))


@numba.njit(inline="always")
def qaxis_angle(ax, ay, az, angle):
    """Rotation by ``angle`` (rad) about the unit axis a: (cos(θ/2), sin(θ/2)·a)."""
    h = 0.5 * angle
    s = np.sin(h)
    return np.cos(h), ax * s, ay * s, az * s


@numba.njit(inline="always")
def qexp(rx, ry, rz):
    """Quaternion of the rotation vector r (exact; Taylor series for |r| < 0.01 rad).

    The series of sin(θ/2)/θ and cos(θ/2) to θ⁴ are exact to < 1e-17 there (the next terms
    are θ⁶/645120 and θ⁶/46080), and most per-sample rotations and corrections are that small.
    """
    th2 = rx * rx + ry * ry + rz * rz
    if th2 < 1e-4:
        k = 0.5 - th2 * (1.0 / 48.0 - th2 / 3840.0)
        w = 1.0 - th2 * (0.125 - th2 / 384.0)
    else:
        th = math.sqrt(th2)
        k = math.sin(0.5 * th) / th
        w = math.cos(0.5 * th)
    return w, k * rx, k * ry, k * rz


@numba.njit(inline="always")
def qmatrix(w, x, y, z):
    """The rotation matrix of a unit q, row by row (r00, r01, r02, r10, …, r22)."""
    return (1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y),
            2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x),
            2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y))


@numba.njit(inline="always")
def cross(ax, ay, az, bx, by, bz):
    """a × b."""
    return ay * bz - az * by, az * bx - ax * bz, ax * by - ay * bx


@numba.njit(inline="always")
def mat_apply(R, b, x, y, z):
    """R[b] v for the rotations R (B, 3, 3) of bone b."""
    return (R[b, 0, 0] * x + R[b, 0, 1] * y + R[b, 0, 2] * z,
            R[b, 1, 0] * x + R[b, 1, 1] * y + R[b, 1, 2] * z,
            R[b, 2, 0] * x + R[b, 2, 1] * y + R[b, 2, 2] * z)


@numba.njit(inline="always")
def rigid_apply(R, t, b, x, y, z):
    """R[b] v + t[b], the skinning transform x ↦ R_b x + t_b of bone b (R (B, 3, 3), t (B, 3))."""
    rx, ry, rz = mat_apply(R, b, x, y, z)
    return rx + t[b, 0], ry + t[b, 1], rz + t[b, 2]


@numba.njit(inline="always")
def skin_point(V, p, idx, w, R, t, translate):
    """Linear blend skinning of point p: Σ_k w[p, k] (R_b V[p] + t_b) over its bones b = idx[p, k]
    (zero weights skipped, k in order); without ``translate`` (a constant) the rotations only,
    as for normals (``t`` is then not read)."""
    vx, vy, vz = V[p, 0], V[p, 1], V[p, 2]
    x = 0.0
    y = 0.0
    z = 0.0
    for k in range(idx.shape[1]):
        ww = w[p, k]
        if ww == 0.0:
            continue
        b = idx[p, k]
        if translate:
            rx, ry, rz = rigid_apply(R, t, b, vx, vy, vz)
        else:
            rx, ry, rz = mat_apply(R, b, vx, vy, vz)
        x += ww * rx
        y += ww * ry
        z += ww * rz
    return x, y, z


@numba.njit(inline="always")
def fk_pose_into(ch, parents, offsets, rest_q, dof_ptr, dof_kind, dof_axis, dof_channel, Q, P, A, O, with_axes):
    """Forward kinematics of one pose ``ch`` (C,), written into Q (B, 4) and P (B, 3).

    Bone b (parents before children): its joint is at P[parent] + Q[parent][r_b]; its rotation
    starts as Q[parent] ∘ q_b and takes its DOFs in order — revolving (kind 0) about the axis
    by the channel's angle, Q ← Q ∘ (axis, angle); prismatic (kind 1) along the current world
    axis by the channel's metres, P ← P + x·Q[axis]. The root's parent is the identity at the
    origin. If ``with_axes`` (a constant at every call site, so the unused branch is compiled
    away), A (D, 3) gets each DOF's world axis and O (D, 3) its pivot, both taken before the DOF
    is applied — the ingredients of the analytic Jacobians (a revolving DOF moves a point x by
    a × (x − o) per radian, a prismatic one by a per metre).
    """
    for b in range(parents.shape[0]):
        par = parents[b]
        if par < 0:
            qw, qx, qy, qz = 1.0, 0.0, 0.0, 0.0
            px, py, pz = 0.0, 0.0, 0.0
        else:
            qw, qx, qy, qz = Q[par, 0], Q[par, 1], Q[par, 2], Q[par, 3]
            px, py, pz = P[par, 0], P[par, 1], P[par, 2]
        rx, ry, rz = qrot(qw, qx, qy, qz, offsets[b, 0], offsets[b, 1], offsets[b, 2])
        px += rx
        py += ry
        pz += rz
        qw, qx, qy, qz = qmul(qw, qx, qy, qz, rest_q[b, 0], rest_q[b, 1], rest_q[b, 2], rest_q[b, 3])
        for k in range(dof_ptr[b], dof_ptr[b + 1]):
            ax, ay, az = dof_axis[k, 0], dof_axis[k, 1], dof_axis[k, 2]
            v = ch[dof_channel[k]]
            if dof_kind[k] == 0:
                if with_axes:
                    A[k, 0], A[k, 1], A[k, 2] = qrot(qw, qx, qy, qz, ax, ay, az)
                    O[k, 0], O[k, 1], O[k, 2] = px, py, pz
                cw, cx, cy, cz = qaxis_angle(ax, ay, az, v)
                qw, qx, qy, qz = qmul(qw, qx, qy, qz, cw, cx, cy, cz)
            else:
                wx, wy, wz = qrot(qw, qx, qy, qz, ax, ay, az)
                if with_axes:
                    A[k, 0], A[k, 1], A[k, 2] = wx, wy, wz
                    O[k, 0], O[k, 1], O[k, 2] = px, py, pz
                px += v * wx
                py += v * wy
                pz += v * wz
        Q[b, 0], Q[b, 1], Q[b, 2], Q[b, 3] = qw, qx, qy, qz
        P[b, 0], P[b, 1], P[b, 2] = px, py, pz


@numba.njit(cache=True)
def fk_axes(ch, parents, offsets, rest_q, dof_ptr, dof_kind, dof_axis, dof_channel):
    """FK of one pose ``ch (C,)`` with the world axis and pivot of every DOF (:func:`fk_pose_into`).

    Returns
    -------
    q : (B, 4) bone → world; p : (B, 3) joint positions; axis : (D, 3); pivot : (D, 3)
    """
    B = parents.shape[0]
    D = dof_kind.shape[0]
    q = np.empty((B, 4))
    p = np.empty((B, 3))
    axis = np.empty((D, 3))
    pivot = np.empty((D, 3))
    fk_pose_into(ch, parents, offsets, rest_q, dof_ptr, dof_kind, dof_axis, dof_channel, q, p, axis, pivot, True)
    return q, p, axis, pivot
