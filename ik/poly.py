"""Real roots of small polynomials on an interval, robust and allocation-light (numba).

Used for the boundary events of the planar sub-problem that have no closed form
(paper III-A.7, "l3 collides with l1", and the free end of l0 touching l2): both reduce
to a degree-6 polynomial in the line parameter. Roots are isolated by the derivative
cascade (the roots of p' split the interval into pieces where p is monotone) and then
found by safeguarded Newton inside a sign-changing bracket, to ~1e-15 relative.
"""

from __future__ import annotations

import numpy as np
from numba import njit

MAX_DEGREE = 8


@njit(cache=True, error_model="numpy")
def polyval(c, n, x):
    """Evaluate ``c[0] x^n + ... + c[n]`` (Horner)."""
    v = c[0]
    for i in range(1, n + 1):
        v = v * x + c[i]
    return v


@njit(cache=True, error_model="numpy")
def _bracketed_root(c, n, a, b, fa, fb, rtol):
    """Root of p in [a, b] where p(a) = fa and p(b) = fb have opposite signs.

    Newton from the regula-falsi point, falling back to bisection whenever a step
    leaves the bracket; the bracket always shrinks, so it cannot diverge.
    """
    x = a - fa * (b - a) / (fb - fa)
    for _ in range(100):
        f = c[0]
        df = 0.0
        for i in range(1, n + 1):
            df = df * x + f
            f = f * x + c[i]
        if f == 0.0:
            return x
        if (f < 0.0) == (fa < 0.0):
            a = x
            fa = f
        else:
            b = x
        if df != 0.0:
            step = f / df
            if abs(step) <= rtol * (1.0 + abs(x)):
                return x - step
            xn = x - step
        else:
            xn = 0.5 * (a + b)
        if not (a < xn < b):
            xn = 0.5 * (a + b)
        if (b - a) <= 4e-16 * (1.0 + abs(a)):
            return xn
        x = xn
    return x


@njit(cache=True, error_model="numpy")
def real_roots(coef, lo, hi, out, double_tol):
    """All real roots of a polynomial in ``[lo, hi]``.

    Parameters
    ----------
    coef : (n+1,) float
        Coefficients, highest power first, n <= MAX_DEGREE.
    lo, hi : float
        The interval searched.
    out : (>= 2n,) float
        Receives the roots (ascending); also receives critical points where
        ``|p| <= double_tol * max|coef|`` (double roots, i.e. tangencies, which have no
        sign change).

    Returns
    -------
    count : int
    """
    n_full = coef.shape[0] - 1
    scale = 0.0
    for i in range(n_full + 1):
        if abs(coef[i]) > scale:
            scale = abs(coef[i])
    if scale == 0.0 or not (hi >= lo):
        return 0
    start = 0
    while start < n_full and abs(coef[start]) <= 1e-14 * scale:
        start += 1
    deg = n_full - start
    if deg <= 0:
        return 0
    # D[k] holds the k-th derivative (degree deg - k), highest power first.
    D = np.zeros((deg + 1, deg + 1))
    for i in range(deg + 1):
        D[0, i] = coef[start + i] / scale
    for k in range(1, deg + 1):
        m = deg - k + 1
        for i in range(m):
            D[k, i] = D[k - 1, i] * (m - i)
    pts = np.empty(deg + 2)
    npts = 0
    new = np.empty(deg + 2)
    for k in range(deg - 1, -1, -1):
        d = deg - k
        cnt = 0
        prev = lo
        fprev = polyval(D[k], d, lo)
        if fprev == 0.0:
            new[cnt] = lo
            cnt += 1
        for j in range(npts + 1):
            nxt = pts[j] if j < npts else hi
            if nxt <= prev and j < npts:
                continue
            fn = polyval(D[k], d, nxt)
            if fn == 0.0:
                if cnt == 0 or new[cnt - 1] != nxt:
                    new[cnt] = nxt
                    cnt += 1
            elif fprev != 0.0 and (fprev < 0.0) != (fn < 0.0):
                # Derivatives' roots only separate the roots of the next level:
                # a loose tolerance there, full precision for p itself.
                new[cnt] = _bracketed_root(D[k], d, prev, nxt, fprev, fn, 1e-15 if k == 0 else 1e-9)
                cnt += 1
            prev = nxt
            fprev = fn
        if k == 0:
            # Tangential (double) roots: critical points where p itself vanishes.
            m = cnt
            for j in range(npts):
                if abs(polyval(D[0], deg, pts[j])) <= double_tol:
                    new[m] = pts[j]
                    m += 1
            for j in range(m):
                out[j] = new[j]
            return m
        for j in range(cnt):
            pts[j] = new[j]
        npts = cnt
    return 0
