"""Critical points and curve segmentation (paper Sect. 3.1, eqs. 19-21).

The curve is sampled densely in u (the paper: 100,001 samples), the local curvature maxima above
a threshold are located and refined to the exact maximum, and the feed each allows is the
junction speed v^R (eq. 21). Maxima whose v^R is below the commanded feedrate are the critical
points; the curve is split into blocks between them.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .limits import Limits
from .nurbs import NurbsCurve

__all__ = ["Segmentation", "find_corners", "chord_error_speed", "centripetal_speed", "junction_speed_limit",
           "find_curvature_maxima", "curvature_peaks", "refine_maxima", "curvature_grid", "segment_curve"]

_GOLDEN = (np.sqrt(5.0) - 1.0) / 2.0
MAXIMUM_U_TOL = 1e-14      # golden-section refinement of a curvature maximum stops at this width
# Curvature samples closer than this (relative) are equal: no maximum on a plateau's ripple.
PLATEAU_RTOL = 1e-12
# An interior knot of multiplicity >= degree is a corner when the tangent turns by more than this.
CORNER_ANGLE_TOL = 1e-9    # [rad]


def chord_error_speed(kappa, chord_error: float, period: float) -> np.ndarray:
    """Eq. 19: v <= (2/T_s) sqrt(rho^2 - (rho - delta)^2), rho = 1/kappa (chord of sagitta delta).

    For delta >= rho the chord is bounded by the diameter: v <= 2 rho / T_s. kappa = 0 gives inf.
    """
    kappa = np.asarray(kappa, dtype=float)
    with np.errstate(divide="ignore", invalid="ignore"):
        rho = np.where(kappa > 0, 1.0 / kappa, np.inf)
        # rho^2 - (rho - d)^2 = d (2 rho - d): written so, it keeps precision for large rho.
        half_chord = np.where(rho > chord_error, np.sqrt(chord_error * (2.0 * rho - chord_error)), rho)
    return 2.0 * half_chord / period


def centripetal_speed(kappa, max_centripetal_acceleration: float) -> np.ndarray:
    """Eq. 20: v <= sqrt(A_cmax rho) = sqrt(A_cmax / kappa)."""
    kappa = np.asarray(kappa, dtype=float)
    with np.errstate(divide="ignore"):
        return np.sqrt(max_centripetal_acceleration / kappa)


def junction_speed_limit(kappa, limits: Limits) -> np.ndarray:
    """Eq. 21: v^R = min{chord-error speed (19), centripetal speed (20), V_max}."""
    return np.minimum(np.minimum(chord_error_speed(kappa, limits.chord_error, limits.period),
                                 centripetal_speed(kappa, limits.max_centripetal_acceleration)),
                      limits.feedrate)


def refine_maxima(curve: NurbsCurve, a: np.ndarray, b: np.ndarray):
    """Golden-section search for the curvature maximum in each [a_i, b_i] (vectorised).

    Returns (u, kappa) arrays.
    """
    a, b = a.astype(float).copy(), b.astype(float).copy()
    c = b - _GOLDEN * (b - a)
    d = a + _GOLDEN * (b - a)
    kc, kd = curve.curvature(c), curve.curvature(d)
    while np.any(b - a > MAXIMUM_U_TOL):
        left = kc >= kd                     # the maximum lies in [a, d]
        b = np.where(left, d, b)
        a = np.where(left, a, c)
        new_c = np.where(left, b - _GOLDEN * (b - a), d)
        new_d = np.where(left, c, a + _GOLDEN * (b - a))
        probe = np.where(left, new_c, new_d)
        kp = curve.curvature(probe)
        kc, kd = np.where(left, kp, kd), np.where(left, kc, kp)
        c, d = new_c, new_d
    u = 0.5 * (a + b)
    return u, curve.curvature(u)


def curvature_grid(n_samples: int, lo: int, hi: int) -> np.ndarray:
    """Entries lo..hi-1 of u = linspace(0, 1, n_samples), bit for bit, without the whole grid."""
    n = int(n_samples)
    u = np.arange(lo, hi, dtype=float) * (1.0 / (n - 1))
    if hi == n:
        u[-1] = 1.0
    return u


def curvature_peaks(curve: NurbsCurve, n_samples: int, index_range):
    """Every grid local maximum of kappa at the samples i0 <= i < i1 of u = linspace(0, 1, n_samples)
    (clipped to the interior), whatever its height: (lo, hi, k) - its neighbours u_{i-1}, u_{i+1}
    (the golden-section bracket) and kappa(u_i). :func:`find_curvature_maxima` keeps those with
    k > its threshold."""
    n = int(n_samples)
    i0, i1 = max(int(index_range[0]), 1), min(int(index_range[1]), n - 1)
    if i1 <= i0:
        return np.zeros(0), np.zeros(0), np.zeros(0)
    u = curvature_grid(n, i0 - 1, i1 + 1)
    k = curve.curvature(u)
    peaks = _peaks(k)
    return u[peaks - 1], u[peaks + 1], k[peaks]


def _peaks(k: np.ndarray) -> np.ndarray:
    """Indices 1..len - 2 of the samples that are local maxima of kappa (any height)."""
    interior = np.arange(1, len(k) - 1)
    ki, kl, kr = k[interior], k[interior - 1], k[interior + 1]
    # A maximum must rise above its left neighbour by more than rounding: on a plateau (a circular
    # arc has constant kappa up to ~1e-16 relative ripple) every ripple would count otherwise.
    with np.errstate(invalid="ignore"):
        rises = (ki - kl > PLATEAU_RTOL * ki) | (np.isinf(ki) & np.isfinite(kl))   # inf: a cusp
    return interior[rises & (ki >= kr)]


def find_curvature_maxima(curve: NurbsCurve, n_samples: int, threshold: float, index_range=None):
    """Interior local maxima of kappa(u) above ``threshold``, refined; returns (u, kappa) arrays.

    Samples u = linspace(0, 1, n_samples); a sample larger than its left neighbour (by more than
    PLATEAU_RTOL) and not smaller than its right one marks a maximum, refined by golden section
    between its neighbours. ``index_range`` (i0, i1) tests only the grid samples i0 <= i < i1
    (clipped to the interior), so consecutive ranges find the maxima of the whole grid piece by
    piece.
    """
    if index_range is not None:
        lo, hi, k = curvature_peaks(curve, n_samples, index_range)
        keep = k > threshold
        if not np.any(keep):
            return np.zeros(0), np.zeros(0)
        return refine_maxima(curve, lo[keep], hi[keep])
    u = np.linspace(0.0, 1.0, int(n_samples))
    k = curve.curvature(u)
    peaks = _peaks(k)
    peaks = peaks[k[peaks] > threshold]
    if peaks.size == 0:
        return np.zeros(0), np.zeros(0)
    return refine_maxima(curve, u[peaks - 1], u[peaks + 1])


def find_corners(curve: NurbsCurve, angle_tol: float = CORNER_ANGLE_TOL) -> np.ndarray:
    """u of the tangent discontinuities: interior knots of multiplicity >= degree where the left
    and right tangents C'(u-), C'(u+) differ in direction by more than ``angle_tol``.

    The feed must stop there (junction speed 0): no finite speed turns a corner within the limits.
    """
    knots, p = curve.knots, curve.degree
    interior, counts = np.unique(knots[p + 1:-p - 1], return_counts=True)
    cand = interior[counts >= p]
    if cand.size == 0:
        return cand
    left = curve.derivatives(cand, 1, from_left=True)[1]
    right = curve.derivatives(cand, 1)[1]
    nl, nr = np.linalg.norm(left, axis=1), np.linalg.norm(right, axis=1)
    with np.errstate(invalid="ignore", divide="ignore"):
        cos = np.einsum("ij,ij->i", left, right) / (nl * nr)
    angle = np.where((nl > 0) & (nr > 0), np.arccos(np.clip(cos, -1.0, 1.0)), np.pi)
    return cand[angle > angle_tol]


@dataclass(frozen=True)
class Segmentation:
    """Result of Sect. 3.1.

    ``candidate_u``/``candidate_kappa``: curvature maxima above the threshold;
    ``critical_u``: those whose junction speed v^R (eq. 21) is below the feedrate, with
    ``critical_speed`` = v^R there [length/s]; ``threshold`` in 1/length of the curve's units;
    ``corner_u``: tangent discontinuities (junction speed 0).
    """

    threshold: float
    candidate_u: np.ndarray
    candidate_kappa: np.ndarray
    critical_u: np.ndarray
    critical_kappa: np.ndarray
    critical_speed: np.ndarray
    corner_u: np.ndarray


def segment_curve(curve: NurbsCurve, limits: Limits, threshold: float, n_samples: int = 100_001) -> Segmentation:
    """Critical points of ``curve`` for ``limits`` (Sect. 3.1)."""
    cu, ck = find_curvature_maxima(curve, n_samples, threshold)
    vr = junction_speed_limit(ck, limits)
    crit = vr < limits.feedrate
    return Segmentation(threshold=threshold, candidate_u=cu, candidate_kappa=ck,
                        critical_u=cu[crit], critical_kappa=ck[crit], critical_speed=vr[crit],
                        corner_u=find_corners(curve))
