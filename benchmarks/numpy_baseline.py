"""The baseline a MATLAB-style user has: the paper's method in plain NumPy, one pose at a time.

Per pose and leg: inverse kinematics (eq. 5), eqs. (6) and (9) as 3x3 linear solves, the body
wrenches of eq. (10), and for each of the 21 load components the virtual motion of set (8) from
eq. (7) as a 6x6 linear solve (platform twist and rod rates), then its virtual power. Written
independently of prr3jax's vectorised code; ``benchmarks/baselines.py`` times it and prints its
agreement with prr3jax.
"""

from __future__ import annotations

import numpy as np


def _perp(v):
    return np.array([-v[1], v[0]])


def _cross(a, b):
    return a[0] * b[1] - a[1] * b[0]


def loads_one_pose(p: dict, pose, vel, acc) -> np.ndarray:
    """``(3, 7)``: f10, f10y, m10, f21x, f21y, f32x, f32y per leg (paper frames)."""
    G, phi = np.asarray(pose[:2]), pose[2]
    vG, w, aG, wd = np.asarray(vel[:2]), vel[2], np.asarray(acc[:2]), acc[2]
    g = p["gravity"]
    legs = []
    for i in range(3):
        u = np.array([np.cos(p["guide_angles"][i]), np.sin(p["guide_angles"][i])])
        a0 = p["base_radius"] * np.array([np.cos(p["base_angles"][i]), np.sin(p["base_angles"][i])])
        sig = p["platform_radius"] * np.array(
            [np.cos(phi + p["platform_angles"][i]), np.sin(phi + p["platform_angles"][i])]
        )
        l1, l2 = p["slider_length"][i], p["rod_length"][i]
        d = G + sig - a0
        s = d @ u - np.sqrt((d @ u) ** 2 - d @ d + l2**2)
        e = (d - s * u) / l2
        rho, q = l2 * e, -sig
        # eq. (6): [u, rho_perp] [v10, w21] = vG + w sigma_perp
        M = np.column_stack([u, _perp(rho)])
        v10, w21 = np.linalg.solve(M, vG + w * _perp(sig))
        w32 = w - w21
        # eq. (9), corrected
        pp = rho + q
        rhs = aG + w21**2 * pp + (w32**2 + 2 * w21 * w32) * q - wd * _perp(q)
        g10, e21 = np.linalg.solve(M, rhs)
        a1 = g10 * u
        ac2 = a1 + p["rod_com"][i] * (e21 * _perp(e) - w21**2 * e)
        F10 = p["slider_mass"][i] * (a1 - g)
        M10 = _cross(p["slider_com"][i] * u, F10)
        F20 = p["rod_mass"][i] * (ac2 - g)
        M20 = p["rod_inertia"][i] * e21 + _cross(p["rod_com"][i] * e, F20)
        legs.append(dict(u=u, e=e, sig=sig, rho=rho, l1=l1, F10=F10, M10=M10, F20=F20, M20=M20))
    F3 = p["platform_mass"] * (aG - g)
    M3G = p["platform_inertia"] * wd
    out = np.zeros((3, 7))
    for j, L in enumerate(legs):
        u, n, e = L["u"], _perp(L["u"]), L["e"]
        openings = [  # (b, v_a1, w10, s21, s32) of set (8)
            (u, u, 0, 0 * u, 0 * u),
            (n, n, 0, 0 * u, 0 * u),
            (L["l1"] * n, 0 * u, 1, 0 * u, 0 * u),
            (u, 0 * u, 0, u, 0 * u),
            (n, 0 * u, 0, n, 0 * u),
            (e, 0 * u, 0, 0 * u, e),
            (_perp(e), 0 * u, 0, 0 * u, _perp(e)),
        ]
        for k, (b, va1, w10, s21, _s32) in enumerate(openings):
            # eq. (7): vG + w3 sigma_i^perp - w2_i rho_i^perp = b delta_ij, unknowns (vG, w3, w2_A..C)
            A = np.zeros((6, 6))
            rhs = np.zeros(6)
            for i, Li in enumerate(legs):
                A[2 * i : 2 * i + 2, 0:2] = np.eye(2)
                A[2 * i : 2 * i + 2, 2] = _perp(Li["sig"])
                A[2 * i : 2 * i + 2, 3 + i] = -_perp(Li["rho"])
                if i == j:
                    rhs[2 * i : 2 * i + 2] = b
            x = np.linalg.solve(A, rhs)
            vGv, w3, w2 = x[:2], x[2], x[3:]
            # virtual power of every body, absolute twists
            power = 0.0
            for i, Li in enumerate(legs):
                if i == j:
                    vA2 = va1 + w10 * L["l1"] * n + s21
                    power += L["F10"] @ va1 + L["M10"] * w10 + Li["F20"] @ vA2 + Li["M20"] * w2[i]
                else:
                    power += Li["M20"] * w2[i]
            power += F3 @ vGv + M3G * w3
            out[j, k] = power
    return out


def loads(p: dict, poses, vels, accs) -> np.ndarray:
    """Loop over poses: ``(N, 3, 7)``."""
    return np.stack([loads_one_pose(p, a, b, c) for a, b, c in zip(poses, vels, accs, strict=True)])
