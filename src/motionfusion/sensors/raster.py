"""Z-buffer rasterizer of triangle meshes into depth images, with per-pixel triangle ids.

:func:`render_depth` draws a triangle mesh (vertices ``(V, 3)`` in the world frame, faces
``(F, 3)`` int) into a depth image as seen by a :class:`~.depth_camera.CameraIntrinsics` at a
:class:`~.depth_camera.CameraPose`, and returns for every pixel the index of the triangle that
is seen there (``-1`` for none). From that index image, per-vertex and per-body-part
visibility (thesis §6.2, eq. 6.2) follow without another render: :func:`visible_vertices`,
:func:`visible_faces`, :func:`label_visibility`.

Algorithm
---------
1. Vertices are moved to the camera frame, ``p_c = R^T (p_w − t)``, and projected once,
   ``u = f_x X/Z + c_x``, ``v = f_y Y/Z + c_y`` (pixel centres at ``(j + 0.5, i + 0.5)``; see
   :mod:`.depth_camera`).
2. Triangles are clipped against the plane ``Z = z_clip`` in camera space
   (Sutherland–Hodgman, giving 0, 1 or 2 triangles) so geometry behind or through the camera
   is handled; intersection points are always computed from the inside vertex towards the
   outside one, so a clipped edge shared by two triangles is clipped identically.
3. Each triangle is scan-converted over its pixel bounding box with edge functions
   ``E_ab(p) = (b_x − a_x)(p_y − a_y) − (b_y − a_y)(p_x − a_x)`` evaluated at pixel centres.
4. Depth is **perspective-correct**: on a planar triangle ``1/Z`` is an affine function of
   the image coordinates, ``1/Z = (w_0/Z_0 + w_1/Z_1 + w_2/Z_2) / (w_0 + w_1 + w_2)`` with the
   screen-space edge weights ``w_k`` (whose sum is the constant 2·area), i.e. exactly the
   triangle's plane intersected with the pixel ray. Per triangle this is folded into
   ``1/Z = A_z u + B_z v + C_z``; the buffer holds ``1/Z`` during the sweep (largest wins, one
   multiply-add per pixel, no division) and is inverted once at the end. On an exact tie the
   lower triangle index wins (triangles are drawn in index order, the test is strict).

Coverage rule
-------------
A pixel belongs to a triangle iff its centre lies inside it, with the **top-left rule** for
centres exactly on an edge: the edge owns the centre if the triangle's interior lies to its
right (a "left" edge, inward normal with positive x) or, for a horizontal edge, below it (a
"top" edge, image y down). Every edge function is evaluated in a canonical vertex order
(lexicographically smaller endpoint first, negated as needed), so the two triangles sharing an
edge see exactly opposite values: a closed mesh covers every pixel centre inside its outline
exactly once — no cracks, no double hits. Degenerate (zero-area) triangles draw nothing.
Both windings are drawn unless ``cull_backfaces=True``, which drops triangles whose normal
``(p_1 − p_0) × (p_2 − p_0)`` (counter-clockwise = outward) points away from the camera.

Range
-----
Geometry in front of ``z_clip`` (default 1 cm) occludes; afterwards pixels whose depth is
outside ``[near, far]`` of the intrinsics are set to NaN *and* their triangle id to −1
(``clip_range=True``, the default), so ``tri_index == -1`` exactly where ``depth`` is NaN.

Why numba and not Embree
------------------------
The thesis uses OpenGL for the visibility test (§6.2). We need the same on machines without a
GPU or display, and inside tests. A z-buffer rasterizer in numba has no binary dependency
beyond numba itself (already required), needs no acceleration structure, so a newly skinned
mesh costs nothing extra per frame, and for a body of ~13 000 triangles at 320×240 a triangle
covers only a few pixels: the work is ~F triangle setups plus ~(covered pixels) edge tests,
which is cheaper than casting W·H rays through a BVH (Embree, via the ``embreex`` binary
wheel or trimesh) that must also be rebuilt whenever the mesh deforms.
``benchmarks/bench_render.py`` measures both on the same mesh and camera (pixel-identical
triangle ids there; numba is several times faster than Embree's static-scene ray casting at
320×240 on one core, and far faster when Embree must rebuild its BVH per frame).
The kernel runs on one thread; render several cameras or frames in parallel processes if
needed.
"""
from __future__ import annotations

import numpy as np
from numba import njit

from .depth_camera import CameraIntrinsics, as_pose
from ..errors import ParameterError

__all__ = [
    "render_depth", "visible_vertices", "visible_faces", "face_pixel_counts",
    "label_visibility", "pixel_normals", "DEFAULT_Z_CLIP",
]

DEFAULT_Z_CLIP = 0.01  # m; geometry closer to the camera centre than this is clipped away
_EYE3 = np.eye(3)
_ZERO3 = np.zeros(3)


@njit(cache=True, inline="always")
def _edge_coeffs(ax, ay, bx, by):
    """(A, B, C) with E_ab(p) = A·p_x + B·p_y + C, computed in canonical vertex order.

    E_ab(p) = (b_x − a_x)(p_y − a_y) − (b_y − a_y)(p_x − a_x). The coefficients are always
    computed from the lexicographically smaller endpoint and negated (exactly) if that is b,
    so swapping a and b negates A, B, C exactly; IEEE rounding is symmetric, so two triangles
    sharing an edge evaluate exactly opposite values at every pixel centre. Written with
    selects rather than branches (the swap is data dependent and unpredictable).
    """
    swap = (ax > bx) | ((ax == bx) & (ay > by))
    sx = bx if swap else ax
    sy = by if swap else ay
    ex = ax if swap else bx
    ey = ay if swap else by
    sg = -1.0 if swap else 1.0
    return sg * (sy - ey), sg * (ex - sx), sg * ((ey - sy) * sx - (ex - sx) * sy)


@njit(cache=True, inline="always")
def _owns(ax, ay, bx, by):
    """Top-left rule for edge a→b of a triangle whose interior has E_ab > 0.

    The inward normal is n = (−(b_y − a_y), b_x − a_x): the edge owns centres lying exactly
    on it if n_x > 0 (interior to the right: a "left" edge) or n_x = 0 and n_y > 0
    (horizontal with the interior below, image y down: a "top" edge).
    """
    return (by < ay) | ((by == ay) & (bx > ax))


@njit(cache=True)
def _render_kernel(verts, faces, R, t, fx, fy, cx, cy, z_clip, near, far, cull, clip_range,
                   depth, index):
    """Fill ``depth`` (H, W) and ``index`` (H, W) in place. ``R`` is camera → world.

    One function on purpose: passing the output arrays to a helper per triangle costs
    reference-count updates that dominate the run time for small triangles.
    """
    H = depth.shape[0]
    W = depth.shape[1]
    # during the sweep ``depth`` holds 1/Z (0 = empty), the largest wins
    for i in range(H):
        for j in range(W):
            depth[i, j] = 0.0
            index[i, j] = -1
    V = verts.shape[0]
    for f in range(faces.shape[0]):
        for r in range(3):
            if faces[f, r] < 0 or faces[f, r] >= V:
                return False
    cam = np.empty((V, 3))
    uv = np.empty((V, 2))
    for k in range(V):
        dx = verts[k, 0] - t[0]
        dy = verts[k, 1] - t[1]
        dz = verts[k, 2] - t[2]
        X = R[0, 0] * dx + R[1, 0] * dy + R[2, 0] * dz
        Y = R[0, 1] * dx + R[1, 1] * dy + R[2, 1] * dz
        Z = R[0, 2] * dx + R[1, 2] * dy + R[2, 2] * dz
        cam[k, 0] = X
        cam[k, 1] = Y
        cam[k, 2] = Z
        if Z > z_clip:
            uv[k, 0] = fx * X / Z + cx
            uv[k, 1] = fy * Y / Z + cy
        else:
            uv[k, 0] = np.nan
            uv[k, 1] = np.nan
    poly = np.empty((4, 3))
    tri = np.empty((3, 3))
    st = np.empty((2, 9))  # screen triangles of the current face: (x, y, z) × 3
    for f in range(faces.shape[0]):
        a = faces[f, 0]
        b = faces[f, 1]
        c = faces[f, 2]
        za = cam[a, 2]
        zb = cam[b, 2]
        zc = cam[c, 2]
        if cull:
            e1x = cam[b, 0] - cam[a, 0]
            e1y = cam[b, 1] - cam[a, 1]
            e1z = zb - za
            e2x = cam[c, 0] - cam[a, 0]
            e2y = cam[c, 1] - cam[a, 1]
            e2z = zc - za
            nx = e1y * e2z - e1z * e2y
            ny = e1z * e2x - e1x * e2z
            nz = e1x * e2y - e1y * e2x
            if not (nx * cam[a, 0] + ny * cam[a, 1] + nz * za < 0.0):
                continue
        ina = za > z_clip
        inb = zb > z_clip
        inc = zc > z_clip
        ntri = 0
        if ina and inb and inc:
            st[0, 0] = uv[a, 0]
            st[0, 1] = uv[a, 1]
            st[0, 2] = za
            st[0, 3] = uv[b, 0]
            st[0, 4] = uv[b, 1]
            st[0, 5] = zb
            st[0, 6] = uv[c, 0]
            st[0, 7] = uv[c, 1]
            st[0, 8] = zc
            ntri = 1
        elif ina or inb or inc:
            # Sutherland–Hodgman against Z = z_clip, keeping the vertex order (a, b, c)
            for r in range(3):
                vid = a if r == 0 else (b if r == 1 else c)
                tri[r, 0] = cam[vid, 0]
                tri[r, 1] = cam[vid, 1]
                tri[r, 2] = cam[vid, 2]
            n = 0
            for r in range(3):
                s = (r + 1) % 3
                pin = tri[r, 2] > z_clip
                qin = tri[s, 2] > z_clip
                if pin:
                    poly[n, 0] = tri[r, 0]
                    poly[n, 1] = tri[r, 1]
                    poly[n, 2] = tri[r, 2]
                    n += 1
                if pin != qin:
                    # always interpolate from the inside vertex to the outside one
                    if pin:
                        ii = r
                        oo = s
                    else:
                        ii = s
                        oo = r
                    tt = (z_clip - tri[ii, 2]) / (tri[oo, 2] - tri[ii, 2])
                    poly[n, 0] = tri[ii, 0] + tt * (tri[oo, 0] - tri[ii, 0])
                    poly[n, 1] = tri[ii, 1] + tt * (tri[oo, 1] - tri[ii, 1])
                    poly[n, 2] = z_clip
                    n += 1
            for m in range(1, n - 1):
                for q in range(3):
                    pv = 0 if q == 0 else m + q - 1
                    st[ntri, 3 * q] = fx * poly[pv, 0] / poly[pv, 2] + cx
                    st[ntri, 3 * q + 1] = fy * poly[pv, 1] / poly[pv, 2] + cy
                    st[ntri, 3 * q + 2] = poly[pv, 2]
                ntri += 1
        for m in range(ntri):
            x0 = st[m, 0]
            y0 = st[m, 1]
            x1 = st[m, 3]
            y1 = st[m, 4]
            x2 = st[m, 6]
            y2 = st[m, 7]
            xmin = min(x0, min(x1, x2))
            xmax = max(x0, max(x1, x2))
            ymin = min(y0, min(y1, y2))
            ymax = max(y0, max(y1, y2))
            # pixel j is a candidate iff xmin <= j + 0.5 <= xmax (NaN fails every test)
            if not (xmax >= 0.5 and ymax >= 0.5 and xmin <= W - 0.5 and ymin <= H - 0.5):
                continue
            A0, B0, C0 = _edge_coeffs(x1, y1, x2, y2)  # edge opposite vertex 0
            A1, B1, C1 = _edge_coeffs(x2, y2, x0, y0)
            A2, B2, C2 = _edge_coeffs(x0, y0, x1, y1)
            area = A2 * x2 + B2 * y2 + C2
            if not (area != 0.0) or not np.isfinite(area):
                continue
            if area > 0.0:
                o0 = _owns(x1, y1, x2, y2)
                o1 = _owns(x2, y2, x0, y0)
                o2 = _owns(x0, y0, x1, y1)
            else:  # clockwise on screen: flip every edge so the interior is positive
                A0 = -A0
                B0 = -B0
                C0 = -C0
                A1 = -A1
                B1 = -B1
                C1 = -C1
                A2 = -A2
                B2 = -B2
                C2 = -C2
                o0 = _owns(x2, y2, x1, y1)
                o1 = _owns(x0, y0, x2, y2)
                o2 = _owns(x1, y1, x0, y0)
            j0 = 0 if xmin < 0.5 else int(np.ceil(xmin - 0.5))
            j1 = W - 1 if xmax > W - 0.5 else int(np.floor(xmax - 0.5))
            i0 = 0 if ymin < 0.5 else int(np.ceil(ymin - 0.5))
            i1 = H - 1 if ymax > H - 0.5 else int(np.floor(ymax - 0.5))
            # 1/Z is affine on the screen: 1/Z(p) = (w0/Z0 + w1/Z1 + w2/Z2) / (w0 + w1 + w2)
            # and w0 + w1 + w2 = |area| for every p, so 1/Z(p) = Az·px + Bz·py + Cz.
            iz0 = 1.0 / (st[m, 2] * abs(area))
            iz1 = 1.0 / (st[m, 5] * abs(area))
            iz2 = 1.0 / (st[m, 8] * abs(area))
            Az = A0 * iz0 + A1 * iz1 + A2 * iz2
            Bz = B0 * iz0 + B1 * iz1 + B2 * iz2
            Cz = C0 * iz0 + C1 * iz1 + C2 * iz2
            for i in range(i0, i1 + 1):
                py = i + 0.5
                r0 = B0 * py + C0
                r1 = B1 * py + C1
                r2 = B2 * py + C2
                rz = Bz * py + Cz
                for j in range(j0, j1 + 1):
                    px = j + 0.5
                    w0 = A0 * px + r0
                    w1 = A1 * px + r1
                    w2 = A2 * px + r2
                    if (w0 < 0.0) | (w1 < 0.0) | (w2 < 0.0):
                        continue
                    if ((w0 == 0.0) & (not o0)) | ((w1 == 0.0) & (not o1)) \
                            | ((w2 == 0.0) & (not o2)):
                        continue
                    iz = Az * px + rz
                    if iz > depth[i, j]:
                        depth[i, j] = iz
                        index[i, j] = f
    for i in range(H):
        for j in range(W):
            if index[i, j] < 0:
                depth[i, j] = np.nan
                continue
            z = 1.0 / depth[i, j]
            if clip_range and (z < near or z > far):
                depth[i, j] = np.nan
                index[i, j] = -1
            else:
                depth[i, j] = z
    return True


def render_depth(vertices, faces, intrinsics: CameraIntrinsics, pose=None, *,
                 cull_backfaces: bool = False, clip_range: bool = True,
                 z_clip: float = DEFAULT_Z_CLIP, out=None):
    """Render a triangle mesh into a depth image with per-pixel triangle ids.

    Parameters
    ----------
    vertices : (V, 3) float array
        Vertex positions in the world frame (camera frame if ``pose`` is None), metres.
        Vertices with NaN coordinates make their triangles draw nothing.
    faces : (F, 3) int array
        Vertex indices of each triangle (counter-clockwise seen from outside if
        ``cull_backfaces``).
    intrinsics : CameraIntrinsics
    pose : CameraPose or (q, t), optional
        Camera → world transform. ``None`` means the vertices are already in the camera frame.
    cull_backfaces : bool
        Skip triangles facing away from the camera (faster for closed meshes; identical result
        for closed, consistently wound meshes).
    clip_range : bool
        Set depth to NaN and id to −1 where depth is outside ``[near, far]``.
    z_clip : float
        Near clipping plane of the rasterizer in metres (see module docstring).
    out : (depth, index) tuple of arrays, optional
        Preallocated ``float64 (H, W)`` and ``int32 (H, W)`` C-contiguous outputs.

    Returns
    -------
    depth : (H, W) float64
        z in metres, NaN where no triangle is seen.
    tri_index : (H, W) int32
        Index into ``faces`` of the visible triangle, −1 where none.
    """
    V = np.ascontiguousarray(vertices, dtype=np.float64)
    Fr = np.asarray(faces)
    if V.ndim != 2 or V.shape[1] != 3:
        raise ParameterError(f"vertices must be (V, 3), got {V.shape}")
    if Fr.ndim != 2 or Fr.shape[1] != 3:
        raise ParameterError(f"faces must be (F, 3), got {Fr.shape}")
    if Fr.size and not np.issubdtype(Fr.dtype, np.integer):
        Ff = np.asarray(Fr, dtype=np.float64)
        if not np.all(np.isfinite(Ff)) or np.any(Ff != np.round(Ff)):
            raise ParameterError("faces must hold integer vertex indices")
    Fc = np.ascontiguousarray(Fr, dtype=np.int64)
    pose = as_pose(pose)
    if pose is None:
        R = _EYE3
        t = _ZERO3
    else:
        R = pose.R
        t = pose.t
    H, W = intrinsics.shape
    if out is None:
        depth = np.empty((H, W), dtype=np.float64)
        index = np.empty((H, W), dtype=np.int32)
    else:
        depth, index = out
        if depth.shape != (H, W) or index.shape != (H, W) or depth.dtype != np.float64 \
                or index.dtype != np.int32:
            raise ParameterError("out must be (float64 (H, W), int32 (H, W)) arrays")
    ok = _render_kernel(V, Fc, R, t, float(intrinsics.fx), float(intrinsics.fy),
                   float(intrinsics.cx), float(intrinsics.cy), float(z_clip),
                   float(intrinsics.near), float(intrinsics.far), bool(cull_backfaces),
                   bool(clip_range), depth, index)
    if not ok:
        raise ParameterError("faces index outside the vertex array")
    return depth, index


# --------------------------------------------------------------------------- visibility
def face_pixel_counts(tri_index, n_faces: int) -> np.ndarray:
    """Number of pixels at which each triangle is the visible one, ``(F,)`` int."""
    ti = np.asarray(tri_index).ravel()
    return np.bincount(ti[ti >= 0], minlength=int(n_faces))[: int(n_faces)]


def visible_faces(tri_index, n_faces: int) -> np.ndarray:
    """Boolean ``(F,)``: the triangle is seen at one pixel centre or more."""
    return face_pixel_counts(tri_index, n_faces) > 0


def visible_vertices(tri_index, faces, n_vertices) -> np.ndarray:
    """Boolean ``(V,)``: the vertex belongs to at least one visible triangle.

    This is the set 𝒱_χ of thesis §6.2 with "visible" meaning "corner of a triangle seen at
    some pixel centre" — the usual reading of an OpenGL item-buffer visibility test. A small
    triangle that covers no pixel centre counts as hidden; a vertex on the silhouette counts as
    visible if one of its triangles is. ``n_vertices`` may be an int or the vertex array.
    """
    faces = np.asarray(faces)
    nv = n_vertices if np.ndim(n_vertices) == 0 else len(n_vertices)
    vis = visible_faces(tri_index, len(faces))
    out = np.zeros(int(nv), dtype=bool)
    out[faces[vis].ravel()] = True
    return out


def label_visibility(tri_index, faces, labels, *, n_labels: int | None = None) -> np.ndarray:
    """Visibility per label (body part), thesis eq. 6.2:

    .. math::  V_b = \\frac{|\\mathcal{M}^b_\\chi \\cap \\mathcal{V}_\\chi|}{|\\mathcal{M}^b_\\chi|}

    Parameters
    ----------
    tri_index : (H, W) int
        From :func:`render_depth`.
    faces : (F, 3) int
    labels : (V,) int
        Body-part label of every vertex, ``0 … n_labels−1``; negative labels are ignored.
    n_labels : int, optional
        Number of labels (default ``labels.max() + 1``).

    Returns
    -------
    (n_labels,) float
        Fraction of each label's vertices that are visible; NaN for a label with no vertices.
    """
    labels = np.asarray(labels)
    if labels.ndim != 1:
        raise ParameterError("labels must be one integer per vertex")
    if n_labels is None:
        L = int(labels.max()) + 1 if labels.size else 0
    else:
        L = int(n_labels)
    vis = visible_vertices(tri_index, faces, len(labels))
    ok = labels >= 0
    total = np.bincount(labels[ok], minlength=L)[:L].astype(float)
    seen = np.bincount(labels[ok & vis], minlength=L)[:L].astype(float)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(total > 0, seen / total, np.nan)


def pixel_normals(tri_index, vertices, faces, pose=None) -> np.ndarray:
    """Camera-frame unit normal ``(H, W, 3)`` of the triangle seen at each pixel.

    Oriented towards the camera whatever the winding; NaN where ``tri_index == -1``.
    Use with :func:`~.depth_camera.incidence_cosine` for grazing-angle effects.
    """
    ti = np.asarray(tri_index)
    V = np.asarray(vertices, dtype=float)
    pose = as_pose(pose)
    if pose is not None:
        V = pose.world_to_camera(V)
    F = np.asarray(faces)
    p0, p1, p2 = V[F[:, 0]], V[F[:, 1]], V[F[:, 2]]
    n = np.cross(p1 - p0, p2 - p0)
    with np.errstate(invalid="ignore", divide="ignore"):
        n /= np.linalg.norm(n, axis=-1, keepdims=True)
    n = np.where(np.sum(n * p0, axis=-1, keepdims=True) > 0, -n, n)
    out = np.full(ti.shape + (3,), np.nan)
    m = ti >= 0
    out[m] = n[ti[m]]
    return out
