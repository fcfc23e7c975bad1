"""Plain-Python twin of ``motionfusion.sensors._orientation_kernels.run_filter``.

Written independently of the kernel's scalar code: 6 × 6 matrices, numpy vectors, the
package's quaternion functions (``motionfusion.rotations``) and a dict of named state instead
of a state vector. Used by the twin tests on random and real inputs.
"""
from __future__ import annotations

import math

import numpy as np

from motionfusion import rotations as rot
from motionfusion.sensors import _orientation_kernels as K


def _lp(tau, h):
    return 1.0 - math.exp(-h / tau)


def twin(acc, gyr, mag, dt, use_mag, prm, flags_in=None):
    """Returns (q (N,4), bias (N,3), offset (N,3), flags (N,) uint8) like the kernel."""
    p = prm._asdict()
    n = acc.shape[0]
    nd = int(np.floor(p["mag_delay"]))
    q_out = np.full((n, 4), np.nan)
    b_out = np.full((n, 3), np.nan)
    o_out = np.full((n, 3), np.nan)
    flags = np.zeros(n, np.uint8)
    P = np.zeros((6, 6))
    H = np.eye(4)
    q = np.array([1.0, 0, 0, 0])
    qi = np.array([1.0, 0, 0, 0])
    b = np.zeros(3)
    ring = np.zeros((nd + 2, 4))
    st = dict(n_ring=0, init=False, heading_known=False, gl=None, al=None, vg=None, rest_t=0.0,
              gate_fail_t=0.0, l1=None, l2=None, mref=None, mcur=None, mcurc=None, cand=[0.0, 0.0],
              cand_t=0.0, dist=False, undist_t=0.0, dist_t=0.0, gap_t=0.0, last_w=None, miss_t=0.0,
              mscale=0.0, hi=np.zeros(3), hi_c=0.0, hi_var=0.0, hi_ok=False)

    def upd(dx, i, z, r, gam):
        s = P[i, i] + r
        if not s > 0:
            return False
        nu = z - dx[i]
        Pi = P[:, i].copy()
        Kg = Pi / s
        dx += gam * Kg * nu
        G = gam[:, None] + gam[None, :] - np.outer(gam, gam)
        P[:] = P - G * np.outer(Kg, Pi)
        return True

    g_rest = np.ones(6)
    g_acc = np.r_[np.ones(3), np.full(3, p["motion_bias_gain"])]
    g_mag = np.r_[0.0, 0.0, 1.0, np.full(3, p["mag_bias_gain"])]

    for k in range(n):
        fl = int(flags_in[k]) & K.F_IMPOSSIBLE if flags_in is not None else 0
        h = dt[k]
        a, w = acc[k], gyr[k]
        acc_ok = not np.isnan(a).any() and np.linalg.norm(a) > 0
        gyr_ok = not np.isnan(w).any()
        m = mag[k] if use_mag else np.zeros(3)
        mag_ok = bool(use_mag) and not np.isnan(m).any() and np.linalg.norm(m) > 0
        mn = float(np.linalg.norm(m)) if mag_ok else 0.0
        if mag_ok and st["mscale"] == 0.0:
            st["mscale"], st["hi_c"] = mn, 1.0
        if not st["init"]:
            if acc_ok:
                u = a / np.linalg.norm(a)
                nv = m - u * (m @ u) if mag_ok else np.zeros(3)
                if not (mag_ok and nv @ nv >= 1e-12 * (m @ m + 1e-300)):
                    nv = np.cross(u, [1.0, 0, 0])
                    if nv[1] ** 2 + nv[2] ** 2 < 1e-6:
                        nv = np.cross(u, [0, 1.0, 0])
                nv = nv / np.linalg.norm(nv)
                q = rot.positive_w(rot.from_matrix(np.stack([np.cross(nv, u), nv, u])))
                P[:] = np.diag([p["init_sigma"] ** 2] * 2 + [p["init_sigma"] ** 2 if mag_ok else math.pi ** 2]
                               + [p["bias_init_sigma"] ** 2] * 3)
                st["heading_known"], st["init"] = bool(mag_ok), True
                if mag_ok:
                    e = rot.rotate(q, m)
                    st["mref"] = [mn, math.asin(max(-1.0, min(1.0, e[2] / mn)))]
                q_out[k], b_out[k] = q, b
                fl |= K.F_INIT
            flags[k] = fl
            continue

        # ---- predict
        held = False
        if gyr_ok:
            st["last_w"], st["miss_t"] = w.copy(), 0.0
        elif h > 0:
            st["miss_t"] += h
            if st["last_w"] is not None and st["miss_t"] <= p["max_dt"]:
                w, held = st["last_w"], True
        gap = (not (gyr_ok or held)) or h > p["max_dt"] or not h > 0
        if gap:
            fl |= K.F_GYR_INVALID
            hh = max(h, 0.0)
            st["gap_t"] += hh
            P[:3, :3] += np.eye(3) * min((p["gap_rate"] * hh) ** 2, math.pi ** 2)
        else:
            if st["gap_t"] > p["max_dt"]:
                st["l1"] = st["gl"] = None
                st["rest_t"] = 0.0
                st["heading_conv"] = False
            st["gap_t"] = 0.0
            sat = gyr_ok and p["gyr_range"] > 0 and bool(np.any(np.abs(w) >= p["gyr_range"]))
            inc = rot.from_rotvec((w - b) * h)
            q = rot.multiply(q, inc)
            qi = rot.normalize(rot.multiply(qi, inc))
            Phi = np.eye(6)
            Phi[:3, 3:] = -rot.to_matrix(q) * h
            P[:] = Phi @ P @ Phi.T
            var = (p["gyr_noise"] ** 2 + p["gyr_scale_noise"] ** 2 * (w @ w)) * h
            if sat or held:
                fl |= K.F_GYR_INVALID
                var += (p["gap_rate"] * h) ** 2
            P[:3, :3] += np.eye(3) * var
        P[3:, 3:] += np.eye(3) * p["bias_noise"] ** 2 * max(h, 0.0)
        dx = np.zeros(6)

        # ---- rest
        if gyr_ok and acc_ok and not gap:
            if st["gl"] is None:
                st["gl"], st["al"], st["vg"] = w.copy(), a.copy(), np.zeros(3)
            else:
                c = _lp(p["rest_tau"], h)
                st["gl"] = st["gl"] + c * (w - st["gl"])
                st["al"] = st["al"] + c * (a - st["al"])
                st["vg"] = st["vg"] + c * ((w - st["gl"]) ** 2 - st["vg"])
            gl, vg = st["gl"], st["vg"]
            dg, da = w - gl, a - st["al"]
            if dg @ dg < p["rest_gyr_th"] ** 2 and da @ da < p["rest_acc_th"] ** 2 and np.all(np.abs(gl) < p["bias_max"]):
                st["rest_t"] += h
            else:
                st["rest_t"] = 0.0
            rest_ok = st["rest_t"] >= p["rest_min_t"]
            if rest_ok:
                lim = p["rest_gate"] ** 2 * (np.diag(P)[3:] + np.maximum(p["rest_noise"] ** 2 / (2 * p["rest_tau"]),
                                                                        h / (2 * p["rest_tau"]) * vg))
                if np.any((gl - b) ** 2 > lim):
                    st["gate_fail_t"] += h
                    if st["gate_fail_t"] >= p["rest_gate_timeout"]:
                        P[3:, 3:] += np.diag((gl - b) ** 2)
                        st["gate_fail_t"] = 0.0
                    else:
                        rest_ok = False
                else:
                    st["gate_fail_t"] = 0.0
            else:
                st["gate_fail_t"] = 0.0
            if rest_ok:
                fl |= K.F_REST
                r = p["rest_noise"] ** 2 / h
                for j in range(3):
                    upd(dx, 3 + j, w[j] - b[j], max(r, vg[j]), g_rest)
        elif gap:
            st["rest_t"] = 0.0

        # ---- gravity
        if acc_ok and h > 0:
            if p["acc_range"] > 0 and bool(np.any(np.abs(a) >= p["acc_range"])):
                st["sat_hold"] = 2 * p["acc_tau"]
            elif st.get("sat_hold", 0.0) > 0:
                st["sat_hold"] = max(st["sat_hold"] - h, 0.0)
            gE = rot.rotate(q, a)
            if st["l1"] is None:
                st["l1"], st["l2"] = gE.copy(), gE.copy()
                st["lp_t"] = h
            else:
                st["lp_t"] += h
                c = max(_lp(p["acc_tau"], h), h / st["lp_t"])  # running mean for the first acc_tau s
                st["l1"] = st["l1"] + c * (gE - st["l1"])
                st["l2"] = st["l2"] + c * (st["l1"] - st["l2"])
            l2 = st["l2"]
            ln = np.linalg.norm(l2)
            if abs(ln - p["gravity"]) <= p["acc_reject"] and not st.get("sat_hold", 0.0) > 0:
                sn = math.hypot(l2[0], l2[1])
                f = math.atan2(sn, l2[2]) / sn if sn > 1e-12 else 1.0 / ln
                r = p["acc_noise"] ** 2 / h
                upd(dx, 0, l2[1] * f, r, g_acc)
                upd(dx, 1, -l2[0] * f, r, g_acc)
                fl |= K.F_ACC

        # ---- magnetometer
        ring[k % (nd + 2)] = qi
        st["n_ring"] = min(st["n_ring"] + 1, nd + 2)
        if mag_ok and h > 0:
            fl |= _mag(st, P, H, dx, ring, q, qi, b, m, mn, h, k, nd, p, upd, g_mag)

        # ---- correction
        if fl & (K.F_REST | K.F_ACC | K.F_MAG):
            cq = rot.from_rotvec(dx[:3])
            q = rot.multiply(cq, q)
            if st["l1"] is not None:
                st["l1"], st["l2"] = rot.rotate(cq, st["l1"]), rot.rotate(cq, st["l2"])
            b = np.clip(b + dx[3:], -p["bias_max"], p["bias_max"])
        q = q / np.linalg.norm(q)
        P[:] = 0.5 * (P + P.T)
        for j in range(3, 6):
            if P[j, j] > p["bias_init_sigma"] ** 2:
                sc = math.sqrt(p["bias_init_sigma"] ** 2 / P[j, j])
                P[j, :] *= sc
                P[:, j] *= sc
        if P[2, 2] > math.pi ** 2:
            sc = math.sqrt(math.pi ** 2 / P[2, 2])
            P[2, :] *= sc
            P[:, 2] *= sc
        q_out[k], b_out[k] = q, b
        if st["hi_ok"]:
            o_out[k] = st["hi"] * st["mscale"]
        flags[k] = fl | K.F_INIT
    return q_out, b_out, o_out, flags


def _mag(st, P, H, dx, ring, q, qi, b, m, mn, h, k, nd, p, upd, g_mag):
    fl = 0
    gn = float(np.linalg.norm(st["gl"] - b)) if st["gl"] is not None else 0.0
    if p["hard_iron_tau"] > 0 and gn >= p["mag_new_min_gyr"]:
        _hard_iron(st, H, m, h, p)
    qq = q
    d = p["mag_delay"]
    nd = int(np.floor(d))
    f = d - nd
    if d > 0 and st["n_ring"] >= nd + (2 if f > 0 else 1):
        old = ring[(k - nd) % (nd + 2)]
        if f > 0:  # fractional latency: normalized blend of the two neighbouring samples
            prev = ring[(k - nd - 1) % (nd + 2)]
            prev = prev if old @ prev >= 0 else -prev
            old = (1 - f) * old + f * prev
            old = old / np.linalg.norm(old)
        qq = rot.multiply(q, rot.multiply(rot.conjugate(qi), old))
    e = rot.rotate(qq, m)
    dip = math.asin(max(-1.0, min(1.0, e[2] / mn)))
    if st["mref"] is None:
        st["mref"] = [mn, dip]
    ac = _lp(p["mag_current_tau"], h) if p["mag_current_tau"] > 0 else 1.0
    if st["mcur"] is None:
        st["mcur"] = [mn, dip]
    else:
        st["mcur"] = [st["mcur"][0] + ac * (mn - st["mcur"][0]), st["mcur"][1] + ac * (dip - st["mcur"][1])]
    cn, cd = st["mcur"]
    nth, dth = p["mag_norm_th"], p["mag_dip_th"]
    if st["hi_ok"]:
        mc = m - st["hi"] * st["mscale"]
        mnc = float(np.linalg.norm(mc))
        if mnc > 0:
            f = rot.rotate(qq, mc)
            dipc = math.asin(max(-1.0, min(1.0, f[2] / mnc)))
            if st["mcurc"] is None:
                st["mcurc"] = [mnc, dipc]
            else:
                st["mcurc"] = [st["mcurc"][0] + ac * (mnc - st["mcurc"][0]),
                               st["mcurc"][1] + ac * (dipc - st["mcurc"][1])]
            rn, rd = st["mref"]
            raw_bad = abs(cn / rn - 1) >= nth or abs(cd - rd) >= dth
            cor_ok = abs(st["mcurc"][0] / rn - 1) < nth and abs(st["mcurc"][1] - rd) < dth
            if raw_bad and cor_ok:
                e = f
                cn, cd = st["mcurc"]
                fl |= K.F_HARD_IRON
    else:
        st["mcurc"] = None
    a_ref = _lp(p["mag_ref_tau"], h)
    ref = st["mref"]
    if abs(cn - ref[0]) < nth * ref[0] and abs(cd - ref[1]) < dth:
        st["undist_t"] += h
        if st["undist_t"] >= p["mag_min_undisturbed"]:
            st["dist"] = False
            st["mref"] = [ref[0] + a_ref * (cn - ref[0]), ref[1] + a_ref * (cd - ref[1])]
    else:
        st["undist_t"] = 0.0
        st["dist"] = True
    cand = st["cand"]
    if abs(cn - cand[0]) < nth * cand[0] and abs(cd - cand[1]) < dth:
        if gn >= p["mag_new_min_gyr"]:
            st["cand_t"] += h
        st["cand"] = cand = [cand[0] + a_ref * (cn - cand[0]), cand[1] + a_ref * (cd - cand[1])]
        if st["dist"] and st["cand_t"] >= p["mag_new_time"]:
            st["mref"] = list(cand)
            st["dist"] = False
            st["undist_t"] = p["mag_min_undisturbed"]
    else:
        st["cand_t"] = 0.0
        st["cand"] = [cn, cd]
    r = p["mag_noise"] ** 2 / h
    if st["dist"] and st["heading_known"]:
        fl |= K.F_MAG_DIST
        if st["dist_t"] <= p["mag_max_reject"]:
            st["dist_t"] += h
            return fl
        r *= p["mag_reject_factor"] ** 2
    else:
        st["dist_t"] = max(st["dist_t"] - p["mag_reject_factor"] * h, 0.0)
    if st.get("heading_conv") and p["mag_tau_min"] > 0:
        kmax = h / p["mag_tau_min"]
        r = max(r, P[2, 2] * (1 / kmax - 1))
    if upd(dx, 2, math.atan2(e[0], e[1]), r, g_mag):
        st["heading_known"] = True
        if P[2, 2] < 2 * p["gyr_noise"] * p["mag_noise"]:
            st["heading_conv"] = True
        fl |= K.F_MAG
    return fl


def _hard_iron(st, H, m, h, p):
    u = m / st["mscale"]
    phi = np.r_[2 * u, 1.0]
    x = np.r_[st["hi"], st["hi_c"]]
    e = u @ u - phi @ x
    lam = math.exp(-h / p["hard_iron_tau"])
    g = H @ phi
    den = lam + phi @ g
    st["hi_var"] += (1 - lam) * (e * e / den - st["hi_var"])
    x = x + g / den * e
    st["hi"], st["hi_c"] = x[:3], x[3]
    H[:] = (H - np.outer(g, g) / den) / lam
    for a in range(4):
        if H[a, a] > 1.0:
            s = math.sqrt(1.0 / H[a, a])
            H[a, :] *= s
            H[:, a] *= s
    hmax = max(H[0, 0], H[1, 1], H[2, 2])
    var = max(st["hi_var"], 0.0)
    st["hi_ok"] = (math.sqrt(var * hmax) < p["hard_iron_max_sigma"] and hmax < 1e-2
                   and var < p["mag_norm_th"] ** 2)
