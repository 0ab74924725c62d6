"""Damping coefficient alpha(e) of the CLIPPED damped Hertz contact, c_n = alpha sqrt(M* k_n).

Why a mapping of its own
------------------------
A head-on impact under the normal law ``M* d2delta/dt2 = -max(0, k_n delta^1.5 + c_n delta^0.25
ddelta/dt)`` with ``c_n = alpha sqrt(M* k_n)`` becomes, in the units ``delta = delta0 x``,
``t = T tau`` with ``T = (M*/k_n)^(2/5) v0^(-1/5)`` and ``delta0 = v0 T``,

    x'' = -max(0, x^1.5 + alpha x^0.25 x'),      x(0) = 0, x'(0) = 1,

which holds no trace of v0, M*, k_n: the restitution depends on alpha ALONE, the same at every impact
speed and for every pair of grains (the tests check it over two decades of speed).

* The linear spring-dashpot mapping ``alpha = 2|ln e|/sqrt(ln^2 e + pi^2)`` solves a different ODE
  (linear spring, constant damping) and is wrong here (e = 0.346 for a target of 0.3).
* The unclipped Hertz mapping ``alpha = sqrt(5)|ln e|/sqrt(ln^2 e + pi^2)`` is right only if F_n may go
  negative (attract) near separation. Our F_n is clipped at zero, as a contact must not pull, and
  with the clip that alpha gives e = 0.397 for 0.3, 0.550 for 0.5, 0.902 for 0.9
  (shared/EQUATIONS.md).

So we integrate the clipped ODE above and root-find alpha. The impact ends physically when the
force first vanishes in the rebound: there ``x^1.25 + alpha x' = 0``, and from then on the force
stays clipped (x falls, x' is constant), the grains fly apart at that speed, so
``e = -x'(tau*)`` at the first zero of the force. The integrator is RK4 with a fixed step from a
series start (``x ~ tau - 16/45 alpha tau^(9/4)``, which handles the ``x^0.25`` singularity at first
touch) and the event is located by bisection on the length of the last RK4 step. alpha(e) is
monotone, found by bisection in alpha; results are cached (``functools.lru_cache``), and
``ALPHA_TABLE`` (e = 0.01, 0.02, ..., 1.00, computed with this module, checked by the tests) gives
an interpolated value and the bracket of the exact solve.

The contact is speed-independent only if the history of the contact follows the ODE: a time step
that resolves the contact time by >= 50 steps gives the target e to well under 0.01.
"""

import functools
import math

import numba
import numpy as np

_N_STEPS = 8000           # RK4 steps per elastic contact time (~3.22 in these units)
_TAU_ELASTIC = 3.2181     # elastic contact time in the units above (2 (5/4)^(2/5) * 1.47164)


@numba.njit(cache=True)
def _rhs(x, v, alpha, clipped):
    xp = x if x > 0.0 else 0.0
    q = math.sqrt(math.sqrt(xp))
    f = xp * q * q + alpha * q * v
    if clipped and f < 0.0:
        f = 0.0
    return -f


@numba.njit(cache=True)
def _rk4(x, v, h, alpha, clipped):
    k1x = v
    k1v = _rhs(x, v, alpha, clipped)
    k2x = v + 0.5 * h * k1v
    k2v = _rhs(x + 0.5 * h * k1x, v + 0.5 * h * k1v, alpha, clipped)
    k3x = v + 0.5 * h * k2v
    k3v = _rhs(x + 0.5 * h * k2x, v + 0.5 * h * k2v, alpha, clipped)
    k4x = v + h * k3v
    k4v = _rhs(x + h * k3x, v + h * k3v, alpha, clipped)
    return (x + h / 6.0 * (k1x + 2.0 * k2x + 2.0 * k3x + k4x),
            v + h / 6.0 * (k1v + 2.0 * k2v + 2.0 * k3v + k4v))


@numba.njit(cache=True)
def _event(x, v, alpha, clipped):
    """> 0 while in contact; crosses zero where the contact ends (force zero, or x = 0)."""
    if x <= 0.0:
        return x
    if clipped:
        return x ** 1.25 + alpha * v
    return x


@numba.njit(cache=True)
def impact(alpha, clipped, n_steps):
    """Integrate one dimensionless impact; return (e, tau_contact, x_max).

    tau_contact is the time to the end of the force (clipped) or to x = 0 (unclipped)."""
    h = _TAU_ELASTIC / n_steps
    t = h
    # series start over [0, h]
    x = h - 16.0 / 45.0 * alpha * h ** 2.25 - 4.0 / 35.0 * h ** 3.5
    v = 1.0 - 0.8 * alpha * h ** 1.25 - 0.4 * h ** 2.5
    xmax = x
    for _ in range(1000 * n_steps):
        x1, v1 = _rk4(x, v, h, alpha, clipped)
        if x1 > xmax:
            xmax = x1
        if v1 < 0.0 and _event(x1, v1, alpha, clipped) <= 0.0:
            lo = 0.0
            hi = h
            for _k in range(60):
                mid = 0.5 * (lo + hi)
                xm, vm = _rk4(x, v, mid, alpha, clipped)
                if vm < 0.0 and _event(xm, vm, alpha, clipped) <= 0.0:
                    hi = mid
                else:
                    lo = mid
            xe, ve = _rk4(x, v, hi, alpha, clipped)
            return -ve, t + hi, xmax
        x = x1
        v = v1
        t += h
    return np.nan, np.nan, xmax


def restitution(alpha, clipped=True, n_steps=_N_STEPS):
    """Restitution coefficient of the (clipped by default) damped Hertz contact for a given alpha."""
    return float(impact(float(alpha), bool(clipped), int(n_steps))[0])


def alpha_hertz_unclipped(e):
    """The unclipped Hertz mapping sqrt(5)|ln e|/sqrt(ln^2 e + pi^2) (right only if F_n may be < 0)."""
    le = abs(math.log(e))
    return math.sqrt(5.0) * le / math.sqrt(le * le + math.pi ** 2)


def alpha_linear(e):
    """The linear spring-dashpot mapping 2|ln e|/sqrt(ln^2 e + pi^2) (wrong for Hertz; reference)."""
    le = abs(math.log(e))
    return 2.0 * le / math.sqrt(le * le + math.pi ** 2)


def _e_of(alpha, clipped):
    e = restitution(alpha, clipped)
    if not math.isfinite(e):
        raise RuntimeError(f"impact integration failed for alpha={alpha}")
    return e


@functools.lru_cache(maxsize=256)
def _alpha_exact(e, clipped, tol):
    if e >= 1.0:
        return 0.0
    lo, hi = 0.0, max(2.0 * alpha_hertz_unclipped(e), 0.1)
    if clipped and ALPHA_TABLE_E[0] <= e:
        guess = alpha_table(e)
        if math.isfinite(guess) and guess > 0.0:
            lo, hi = 0.99 * guess, 1.01 * guess + 1e-6
    while lo > 0.0 and _e_of(lo, clipped) < e:       # e(lo) >= e >= e(hi), e falls with alpha
        lo = 0.0 if lo < 1e-9 else 0.5 * lo
    while _e_of(hi, clipped) > e:
        hi *= 2.0
    while hi - lo > tol * max(hi, 1e-6):
        mid = 0.5 * (lo + hi)
        if _e_of(mid, clipped) > e:
            lo = mid
        else:
            hi = mid
    return 0.5 * (lo + hi)


def alpha_from_restitution(e, clipped=True, exact=True, tol=1e-9):
    """alpha such that the damped Hertz contact rebounds with restitution e (0 < e <= 1).

    clipped=True (default): for F_n clipped at zero, as in :func:`law.hertz_normal_force`.
    exact=False: interpolation in ``ALPHA_TABLE`` (:func:`alpha_table`; the restitution it gives
    is off by < 2e-4 near e = 0.015 and by < 2e-5 for e >= 0.1); exact=True: root-find, cached.
    """
    e = float(e)
    if not (0.0 < e <= 1.0):
        raise ValueError(f"restitution coefficient must lie in (0, 1], got {e}")
    if e == 1.0:
        return 0.0
    if not clipped:
        return _alpha_exact(e, False, tol)
    if not exact and e >= ALPHA_TABLE_E[0]:
        return alpha_table(e)
    return _alpha_exact(e, True, tol)


def alpha_table(e):
    """alpha(e) interpolated from ``ALPHA_TABLE`` (clipped contact), e in [0.01, 1].

    Interpolates g = alpha/|ln e| linearly in ln e: g is smooth and tends to a finite value as
    e -> 1 (alpha ~ |ln e| there) and grows only slowly as e -> 0."""
    if e >= 1.0:
        return 0.0
    le = math.log(e)
    g = np.interp(le, _LN_E, _G_TABLE)
    return float(abs(le) * g)


def build_table(e_values, tol=1e-10):
    """Recompute the table (used to generate ``ALPHA_TABLE``; a test checks a few entries)."""
    return np.array([_alpha_exact(float(e), True, tol) if e < 1.0 else 0.0 for e in e_values])


ALPHA_TABLE_E = np.round(np.linspace(0.01, 1.0, 100), 2)
# Generated by build_table(ALPHA_TABLE_E) with _N_STEPS = 8000.
ALPHA_TABLE = np.array([
    10.74864819, 7.38556026, 5.87897085, 4.97291352, 4.34992631, 3.88699469, 3.52504400, 3.23168031,
    2.98744704, 2.77985255, 2.60045702, 2.44332311, 2.30413484, 2.17966843, 2.06746017, 1.96559014,
    1.87253664, 1.78707575, 1.70821016, 1.63511784, 1.56711419, 1.50362378, 1.44415890, 1.38830300,
    1.33569789, 1.28603354, 1.23904008, 1.19448132, 1.15214952, 1.11186109, 1.07345313, 1.03678045,
    1.00171325, 0.96813499, 0.93594075, 0.90503574, 0.87533410, 0.84675783, 0.81923587, 0.79270335,
    0.76710091, 0.74237408, 0.71847280, 0.69535095, 0.67296600, 0.65127858, 0.63025227, 0.60985326,
    0.59005014, 0.57081368, 0.55211663, 0.53393356, 0.51624070, 0.49901580, 0.48223804, 0.46588785,
    0.44994687, 0.43439783, 0.41922447, 0.40441147, 0.38994439, 0.37580958, 0.36199415, 0.34848589,
    0.33527326, 0.32234531, 0.30969167, 0.29730248, 0.28516839, 0.27328049, 0.26163032, 0.25020982,
    0.23901132, 0.22802751, 0.21725138, 0.20667629, 0.19629586, 0.18610402, 0.17609494, 0.16626305,
    0.15660303, 0.14710977, 0.13777837, 0.12860414, 0.11958258, 0.11070936, 0.10198034, 0.09339153,
    0.08493908, 0.07661933, 0.06842871, 0.06036381, 0.05242135, 0.04459815, 0.03689117, 0.02929745,
    0.02181417, 0.01443858, 0.00716804, 0.00000000,
])
_LN_E = np.log(ALPHA_TABLE_E[:-1])
_G_TABLE = ALPHA_TABLE[:-1] / np.abs(_LN_E)
