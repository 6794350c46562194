"""Closed-form youBot answers from the paper and notes/math.md, independent of geoplan's code.

Used as test oracles: eq. 14 (position), eq. 17 (metric with theta4 = pi/2), the Christoffel
symbols printed correctly in notes/math.md, and the exact inverse kinematics of a straight line
(a planar two-link problem once joint 4 is held at pi/2).
"""

import numpy as np

L1, L2, L3, L4, L5 = 0.075, 0.155, 0.135, 0.081, 0.137
L45 = L4 + L5
LOWER = np.array([-2.95, -1.13, -2.64, -1.79, -2.92])
UPPER = np.array([2.95, 1.57, 2.55, 1.79, 2.92])
PAPER_START = np.array([0, np.pi / 6, np.pi / 3, np.pi / 2, 0])
PAPER_GOAL = np.array([np.pi / 18, np.pi / 12, np.pi / 18, np.pi / 2, 0])
# Distal part with theta4 = pi/2: l3 (s23, c23) + l45 (c23, -s23) = LD (sin, cos)(theta23 + PHI).
LD = np.hypot(L3, L45)
PHI = np.arctan2(L45, L3)


def position(q):
    """Eq. 14 [m]."""
    t1, t2, t3, t4 = q[0], q[1], q[2], q[3]
    h = L2 * np.sin(t2) + L3 * np.sin(t2 + t3) + L45 * np.sin(t2 + t3 + t4)
    z = L1 + L2 * np.cos(t2) + L3 * np.cos(t2 + t3) + L45 * np.cos(t2 + t3 + t4)
    return np.array([np.cos(t1) * h, np.sin(t1) * h, z])


def metric17(q):
    """Eq. 17: G over joints 1-3 with theta4 = pi/2 [m^2/rad^2]."""
    t2, t3 = q[1], q[2]
    h = L2 * np.sin(t2) + L3 * np.sin(t2 + t3) + L45 * np.cos(t2 + t3)
    g22 = L2**2 + L3**2 + L45**2 + 2 * L2 * L3 * np.cos(t3) - 2 * L2 * L45 * np.sin(t3)
    g23 = L3**2 + L45**2 + L2 * L3 * np.cos(t3) - L2 * L45 * np.sin(t3)
    g33 = L3**2 + L45**2
    return np.array([[h**2, 0, 0], [0, g22, g23], [0, g23, g33]])


def christoffel_1_13(q):
    """Gamma^1_13 as corrected in notes/math.md."""
    t2, t3 = q[1], q[2]
    s23, c23 = np.sin(t2 + t3), np.cos(t2 + t3)
    return (L3 * c23 - L45 * s23) / (L2 * np.sin(t2) + L3 * s23 + L45 * c23)


def christoffel_1_12(q):
    """Gamma^1_12 as in notes/math.md."""
    t2, t3 = q[1], q[2]
    s23, c23 = np.sin(t2 + t3), np.cos(t2 + t3)
    h = L2 * np.sin(t2) + L3 * s23 + L45 * c23
    return (L2 * np.cos(t2) + L3 * c23 - L45 * s23) / h


def branch(q):
    """(sign of H, sign of the elbow angle gamma = theta3 + PHI) of a configuration."""
    t2, t3 = q[1], q[2]
    h = L2 * np.sin(t2) + L3 * np.sin(t2 + t3) + L45 * np.cos(t2 + t3)
    return np.sign(h), np.sign(np.sin(t3 + PHI))


def ik(p, signs, theta1_near=0.0):
    """Joints 1-3 (theta4 = pi/2, theta5 = 0) putting the end-effector at p, on branch ``signs``.

    Returns (q (5,), margin): margin = min(|H|, |sin gamma|) measures the distance from the two
    singularities of eq. 17 (det G = H^2 l2^2 LD^2 sin^2 gamma); NaNs when p is out of reach.
    """
    h_sign, elbow = signs
    x, y, z = p
    h = h_sign * np.hypot(x, y)
    t1 = np.arctan2(h_sign * y, h_sign * x)
    t1 += 2 * np.pi * np.round((theta1_near - t1) / (2 * np.pi))
    zp = z - L1
    r2 = h**2 + zp**2
    cos_g = (r2 - L2**2 - LD**2) / (2 * L2 * LD)
    if abs(cos_g) > 1:
        return np.full(5, np.nan), 0.0
    gamma = elbow * np.arccos(cos_g)
    alpha = np.arctan2(h, zp) - np.arctan2(LD * np.sin(gamma), L2 + LD * np.cos(gamma))
    q = np.array([t1, alpha, gamma - PHI, np.pi / 2, 0.0])
    return q, min(abs(h), abs(np.sin(gamma)))


def line_ik(start, goal, s):
    """Exact joint path (len(s), 5) of the straight line from p(start) to p(goal), start's branch."""
    p0, p1 = position(start), position(goal)
    signs = branch(start)
    out, t1 = [], start[0]
    for sm in np.atleast_1d(s):
        q, _ = ik(p0 + sm * (p1 - p0), signs, t1)
        t1 = q[0]
        out.append(q)
    return np.array(out)


def line_margin(start, goal, samples=2001):
    """(within limits everywhere, smallest singularity margin, ends at goal) of the line's exact IK."""
    p0, p1 = position(start), position(goal)
    signs = branch(start)
    t1, margin, inside, q = start[0], np.inf, True, start
    for sm in np.linspace(0, 1, samples):
        q, m = ik(p0 + sm * (p1 - p0), signs, t1)
        if np.isnan(q).any():
            return False, 0.0, False
        t1 = q[0]
        margin = min(margin, m)
        inside &= bool(np.all(q >= LOWER) and np.all(q <= UPPER))
    return inside, margin, bool(np.allclose(q, goal, atol=1e-9))


def distance_to_line(points, a, b):
    """Distance of each point (m, 3) from the segment's line through a and b [m]."""
    d = (b - a) / np.linalg.norm(b - a)
    rel = points - a
    return np.linalg.norm(rel - np.outer(rel @ d, d), axis=1)


def central_differences(f, x, h=1e-6):
    """d f / d x (columns) by central differences: truncation ~h^2 |f'''| ~ 1e-12 to 1e-13,
    rounding ~1e-16 |f| / h ~ 1e-10."""
    x = np.asarray(x, dtype=float)
    return np.column_stack([(f(x + h * e) - f(x - h * e)) / (2 * h) for e in np.eye(len(x))])
