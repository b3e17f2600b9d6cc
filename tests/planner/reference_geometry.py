"""Independent references for the planner's geometry, written from first principles.

* Dubins lengths by the classic circle-tangent construction (centres of the turning circles, outer and
  inner tangents, and the 2R-circle intersections for CCC words), not the normalised formulas the
  planner uses.
* Path end poses by numerical quadrature of the unicycle (Simpson's rule), not closed-form arcs.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.integrate import simpson

TWO_PI = 2.0 * math.pi


def _mod(angle):
    return angle % TWO_PI


def _left_centre(x, y, h, r):
    return np.array([x - r * math.sin(h), y + r * math.cos(h)])


def _right_centre(x, y, h, r):
    return np.array([x + r * math.sin(h), y - r * math.cos(h)])


def reference_dubins_length(start, goal, r) -> float:
    """Shortest Dubins length by geometry. start/goal are (x, y, heading CCW from east)."""
    x0, y0, h0 = start
    x1, y1, h1 = goal
    candidates = []
    for first, last in (("L", "L"), ("R", "R"), ("L", "R"), ("R", "L")):
        c0 = _left_centre(x0, y0, h0, r) if first == "L" else _right_centre(x0, y0, h0, r)
        c1 = _left_centre(x1, y1, h1, r) if last == "L" else _right_centre(x1, y1, h1, r)
        delta = c1 - c0
        dist = math.hypot(*delta)
        psi = math.atan2(delta[1], delta[0])
        if first == last:
            line, phi = dist, psi
        else:
            if dist < 2 * r:
                continue
            line = math.sqrt(max(dist * dist - 4 * r * r, 0.0))
            phi = psi + math.atan2(2 * r, line) if first == "L" else psi - math.atan2(2 * r, line)
        t = _mod(phi - h0) if first == "L" else _mod(h0 - phi)
        q = _mod(h1 - phi) if last == "L" else _mod(phi - h1)
        candidates.append(r * (t + q) + line)
    for outer in ("L", "R"):
        centre = _left_centre if outer == "L" else _right_centre
        c0, c2 = centre(x0, y0, h0, r), centre(x1, y1, h1, r)
        delta = c2 - c0
        dist = math.hypot(*delta)
        if dist > 4 * r or dist == 0.0:
            continue
        mid = (c0 + c2) / 2
        offset = math.sqrt(max(4 * r * r - (dist / 2) ** 2, 0.0))
        normal = np.array([-delta[1], delta[0]]) / dist
        for sign in (1, -1):
            c1 = mid + sign * offset * normal
            m01, m12 = (c0 + c1) / 2, (c1 + c2) / 2
            if outer == "L":
                # On a left circle, the point c + r(sin phi, -cos phi) has heading phi.
                phi1 = math.atan2(-(m01 - c0)[0], (m01 - c0)[1]) + math.pi
                phi2 = math.atan2(-(m12 - c2)[0], (m12 - c2)[1]) + math.pi
                t, p, q = _mod(phi1 - h0), _mod(phi1 - phi2), _mod(h1 - phi2)
            else:
                phi1 = math.atan2((m01 - c0)[0], -(m01 - c0)[1]) + math.pi
                phi2 = math.atan2((m12 - c2)[0], -(m12 - c2)[1]) + math.pi
                t, p, q = _mod(h0 - phi1), _mod(phi2 - phi1), _mod(phi2 - h1)
            candidates.append(r * (t + p + q))
    return min(candidates)


def integrate_segments(start, segments, points_per_segment: int = 4001):
    """End pose of (curvature, length) segments from start by quadrature of x' = cos h, y' = sin h."""
    x, y, h = start
    for curvature, length in segments:
        s = np.linspace(0.0, length, points_per_segment)
        heading = h + curvature * s
        x += simpson(np.cos(heading), x=s)
        y += simpson(np.sin(heading), x=s)
        h += curvature * length
    return x, y, h
