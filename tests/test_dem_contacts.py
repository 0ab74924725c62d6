"""Clump contacts (hpc_sphdem.dem.contacts) and DEM-only dynamics (hpc_sphdem.dem.two_body).

2-D convention used throughout: a disc of radius R has mass M = rho_s * pi R^2 (per unit thickness)
and moment of inertia I = M R^2 / 2.
"""

import math

import numpy as np
import pytest

from hpc_sphdem.dem import contact_geometry as cg
from hpc_sphdem.dem import damping, law
from hpc_sphdem.dem.contacts import dem_forces, empty_history
from hpc_sphdem.dem.two_body import (bounding_radii, pack_clumps, ring_clump, simulate,
                                     suggest_dt)

E, NU, MU = 1e8, 0.2, 0.45             # Table I
R, RHO = 1e-3, 2650.0
M = RHO * math.pi * R * R
INERTIA = 0.5 * M * R * R
E_STAR = law.effective_modulus(E, NU, E, NU)
DP = 2 * R / 30
DISC = np.zeros((1, 2))                # a one-disc clump of radius R is the exact disc


def _grains(offset_list, r_s):
    offs, start = pack_clumps(offset_list)
    return offs, start, bounding_radii(offs, start, r_s)


def _call(pos, vel, offs, start, r_s, angle=None, omega=None, mass=None, radius=None,
          mobile=None, planes=None, period_x=0.0, alpha=0.4, dt=1e-6, hist=None, bound=None):
    pos = np.asarray(pos, float)
    n = len(pos)
    if bound is None:
        bound = bounding_radii(offs, start, r_s)
    hk, hf = empty_history() if hist is None else hist
    return dem_forces(pos, np.zeros(n) if angle is None else angle, vel,
                      np.zeros(n) if omega is None else omega,
                      np.full(n, M) if mass is None else mass,
                      np.full(n, R) if radius is None else radius, bound,
                      np.ones(n, np.int8) if mobile is None else mobile, offs, start, r_s,
                      np.zeros((0, 6)) if planes is None else planes, period_x,
                      E, NU, MU, alpha, dt, hk, hf)


# ----------------------------------------------------------------- reference (brute force)
def _reference(pos, angle, vel, omega, mass, radius, mobile, offs, start, r_s, planes, period_x,
               alpha, dt):
    n = len(pos)
    sp = []
    for i in range(n):
        c, s = math.cos(angle[i]), math.sin(angle[i])
        o = offs[start[i]:start[i + 1]]
        sp.append(pos[i] + np.column_stack([c * o[:, 0] - s * o[:, 1], s * o[:, 0] + c * o[:, 1]]))
    force = np.zeros((n, 2))
    torque = np.zeros(n)
    keys = []

    def apply(i, j, delta, nrm, cpt, xj, vj, wj, m_j):
        r_i = cpt - pos[i]
        v = vel[i] + omega[i] * np.array([-r_i[1], r_i[0]])
        if j >= 0:
            r_j = cpt - xj
            v = v - vj - wj * np.array([-r_j[1], r_j[0]])
        else:
            v = v - vj
        t = np.array([-nrm[1], nrm[0]])
        m_i = mass[i] if mobile[i] else math.inf
        r_star = law.effective_radius(radius[i], radius[j]) if j >= 0 else radius[i]
        k_n = law.normal_stiffness(E_STAR, r_star)
        c_n = law.normal_damping(alpha, law.effective_mass(m_i, m_j), k_n)
        f_n = law.hertz_normal_force(delta, v @ nrm, k_n, c_n)
        k_t, c_t = law.tangential_coefficients(k_n, c_n, delta)
        f_t, _ = law.tangential_force(0.0, v @ t, k_t, c_t, dt, MU, f_n, law.DEFAULT_FRICTION_SPEED)
        f = f_n * nrm + f_t * t
        force[i] += f
        torque[i] += r_i[0] * f[1] - r_i[1] * f[0]
        if j >= 0:
            force[j] -= f
            torque[j] -= r_j[0] * f[1] - r_j[1] * f[0]

    for i in range(n):
        if not mobile[i]:
            continue
        for p, pl in enumerate(planes):
            d = (sp[i] - pl[:2]) @ pl[2:4]
            k = int(np.argmin(d))
            if d[k] < r_s:
                delta = r_s - d[k]
                keys.append((i, -1 - p))
                apply(i, -1, delta, pl[2:4], sp[i][k] - (r_s - delta / 2) * pl[2:4], None,
                      pl[4:6], None, math.inf)
    for i in range(n):
        for j in range(i + 1, n):
            if not (mobile[i] or mobile[j]):
                continue
            shift = np.zeros(2)
            if period_x > 0:
                shift[0] = period_x * math.floor((pos[i, 0] - pos[j, 0]) / period_x + 0.5)
            spj = sp[j] + shift
            dd = np.linalg.norm(sp[i][:, None, :] - spj[None, :, :], axis=2)
            a, b = np.unravel_index(np.argmin(dd), dd.shape)
            if dd[a, b] < 2 * r_s:
                delta = 2 * r_s - dd[a, b]
                nrm = (sp[i][a] - spj[b]) / dd[a, b]
                keys.append((i, j))
                apply(i, j, delta, nrm, spj[b] + (r_s - delta / 2) * nrm, pos[j] + shift, vel[j],
                      omega[j], mass[j] if mobile[j] else math.inf)
    return force, torque, sorted(keys)


def _random_system(rng, n, L, H, periodic):
    r_s = 0.2 * R
    offs_list, radius = [], []
    for _ in range(n):
        a = rng.uniform(0.8, 1.2) * R
        b = rng.uniform(0.6, 1.0) * a          # elliptic-ish rings of discs: non-circular clumps
        th = np.linspace(0, 2 * np.pi, 16, endpoint=False)
        offs_list.append(np.column_stack([(a - r_s) * np.cos(th), (b - r_s) * np.sin(th)]))
        radius.append(math.sqrt(a * b))
    offs, start = pack_clumps(offs_list)
    pos = np.column_stack([rng.uniform(-0.3 * L, 1.3 * L if periodic else L, n),
                           rng.uniform(0.5 * R, H - 0.5 * R, n)])
    return dict(pos=pos, angle=rng.uniform(0, 2 * np.pi, n), vel=rng.normal(0, 0.05, (n, 2)),
                omega=rng.normal(0, 30.0, n), mass=M * rng.uniform(0.5, 2.0, n),
                radius=np.array(radius), offs=offs, start=start, r_s=r_s)


@pytest.mark.parametrize("periodic", [False, True])
def test_matches_brute_force_reference(periodic):
    rng = np.random.default_rng(3 + periodic)
    n, L, H = 60, 14 * R, 12 * R
    s = _random_system(rng, n, L, H, periodic)
    mobile = np.ones(n, np.int8)
    mobile[:5] = 0
    planes = np.array([[0, 0, 0, 1, 0.01, 0], [0, H, 0, -1, -0.01, 0]], float)
    period_x = L if periodic else 0.0
    alpha, dt = 0.4, 1e-6
    bound = bounding_radii(s["offs"], s["start"], s["r_s"])
    f, tq, st, pf, hk, hf = dem_forces(s["pos"], s["angle"], s["vel"], s["omega"], s["mass"],
                                       s["radius"], bound, mobile, s["offs"], s["start"],
                                       s["r_s"], planes, period_x, E, NU, MU, alpha, dt)
    rf, rt, rkeys = _reference(s["pos"], s["angle"], s["vel"], s["omega"], s["mass"], s["radius"],
                               mobile, s["offs"], s["start"], s["r_s"], planes, period_x, alpha,
                               dt)
    assert len(rkeys) > 20
    assert [tuple(k) for k in hk] == rkeys
    scale = np.abs(rf).max()
    np.testing.assert_allclose(f, rf, rtol=0, atol=1e-9 * scale)
    np.testing.assert_allclose(tq, rt, rtol=0, atol=1e-9 * scale * R)
    if not periodic:
        # plane reactions balance what the planes do to the grains (all contacts accounted for)
        np.testing.assert_allclose(f.sum(axis=0) + pf.sum(axis=0), 0, atol=1e-12 * scale)


def test_newton_third_law_exact_and_angular_momentum():
    rng = np.random.default_rng(7)
    s = _random_system(rng, 40, 10 * R, 10 * R, False)
    bound = bounding_radii(s["offs"], s["start"], s["r_s"])
    f, tq, st, pf, hk, hf = dem_forces(s["pos"], s["angle"], s["vel"], s["omega"], s["mass"],
                                       s["radius"], bound, np.ones(40, np.int8), s["offs"],
                                       s["start"], s["r_s"], None, 0.0, E, NU, MU, 0.4, 1e-6)
    assert len(hk) > 10
    scale = np.abs(f).sum()
    assert np.abs(f.sum(axis=0)).max() < 1e-13 * scale
    ang = (s["pos"][:, 0] * f[:, 1] - s["pos"][:, 1] * f[:, 0]).sum() + tq.sum()
    assert abs(ang) < 1e-13 * scale * 10 * R
    # a single pair: equal and opposite to the last bit
    i, j = hk[0]
    two = [i, j]
    offs2, start2 = pack_clumps([s["offs"][s["start"][k]:s["start"][k + 1]] for k in two])
    f2, tq2, st2, _, hk2, _ = dem_forces(s["pos"][two], s["angle"][two], s["vel"][two],
                                         s["omega"][two], s["mass"][two], s["radius"][two],
                                         bound[two], np.ones(2, np.int8), offs2, start2, s["r_s"],
                                         None, 0.0, E, NU, MU, 0.4, 1e-6)
    assert len(hk2) == 1
    assert np.array_equal(f2[0], -f2[1])
    # stresslet summed over the pair: r_I (x) f - r_J (x) f = (X_J - X_I) (x) f_I
    d = s["pos"][i] - s["pos"][j]
    expect = np.outer(-d, f2[0]).ravel()
    np.testing.assert_allclose(st2.sum(axis=0), expect, atol=1e-12 * np.abs(expect).max())


def test_head_on_stresslet_and_normal_direction():
    d = 2 * R - 1e-5
    offs, start, bound = _grains([DISC, DISC], R)
    f, tq, st, pf, hk, hf = _call([[-d / 2, 0], [d / 2, 0]], np.zeros((2, 2)), offs, start, R)
    assert f[0, 0] < 0 < f[1, 0]                                  # repulsion
    k_n = law.normal_stiffness(E_STAR, R / 2)
    assert f[1, 0] == pytest.approx(k_n * 1e-5 ** 1.5, rel=1e-12)
    assert st[0, 0] == pytest.approx((R - 0.5e-5) * f[0, 0], rel=1e-12)   # r_x f_x < 0
    assert np.all(st[:, 1:3] == 0) and np.all(tq == 0)
    assert [tuple(k) for k in hk] == [(0, 1)]


def test_friction_slows_sliding_on_wall():
    offs, start, bound = _grains([DISC], R)
    planes = np.array([[0, 0, 0, 1, 0, 0]], float)
    for dt in (1e-7, 1e-3):          # also when k_t dt is far above the damping constant
        f, tq, st, pf, hk, hf = _call([[0, R - 1e-5]], [[0.3, 0]], offs, start, R, planes=planes,
                                      dt=dt)
        assert f[0, 0] < 0            # opposes the sliding
        assert tq[0] < 0              # spins the disc up clockwise, toward rolling to the right
        assert pf[0, 0] == -f[0, 0] and pf[0, 1] == -f[0, 1]
        assert [tuple(k) for k in hk] == [(0, -1)]
    # a wall moving under a resting disc drags it along
    moving = np.array([[0, 0, 0, 1, -0.3, 0]], float)
    f, *_ = _call([[0, R - 1e-5]], [[0.0, 0]], offs, start, R, planes=moving)
    assert f[0, 0] < 0


def test_contact_across_periodic_seam():
    L = 20 * R
    offs, start, bound = _grains([DISC, DISC], R)
    vel = np.array([[0.01, 0.02], [-0.03, 0.0]])
    seam = np.array([[0.5 * R, 0.0], [L - 1.45 * R, 0.1 * R]])
    f, tq, st, pf, hk, hf = _call(seam, vel, offs, start, R, period_x=L)
    assert [tuple(k) for k in hk] == [(0, 1)]
    assert f[0, 0] > 0 > f[1, 0]      # grain 0 pushed away from grain 1's image to its left
    inner = seam.copy()
    inner[1, 0] -= L                  # the same pair, no seam involved
    g, tq2, *_ = _call(inner, vel, offs, start, R)
    np.testing.assert_allclose(f, g, rtol=1e-9)
    np.testing.assert_allclose(tq, tq2, rtol=1e-9, atol=1e-20)
    # out of range across the seam: nothing
    far = np.array([[0.5 * R, 0.0], [L - 1.6 * R, 0.0]])
    f3, _, _, _, hk3, _ = _call(far, vel, offs, start, R, period_x=L)
    assert len(hk3) == 0 and np.all(f3 == 0)


def test_history_accumulates_and_is_dropped_when_contact_opens():
    offs, start, bound = _grains([DISC, DISC], R)
    d = 2 * R - 2e-5
    pos = np.array([[0, 0], [d, 0]])
    vel = np.array([[0, 1e-3], [0, 0]])              # tangential sliding, small
    dt = 1e-7
    # alpha = 0: no dashpot, so the spring alone is below the cap (with Table I damping the
    # tangential dashpot exceeds the sigmoidal cap at any slip speed for this contact)
    kw = dict(dt=dt, alpha=0.0)
    out1 = _call(pos, vel, offs, start, R, **kw)
    hist1 = out1[4], out1[5]
    assert [tuple(k) for k in hist1[0]] == [(0, 1)]
    fs1 = hist1[1][0].copy()
    assert fs1[0] == 0 and fs1[1] < 0                # spring force on grain 0 opposes its +y slip
    out2 = _call(pos, vel, offs, start, R, hist=hist1, **kw)
    np.testing.assert_allclose(out2[5][0], 2 * fs1, rtol=1e-12)
    assert out2[0][0, 1] == pytest.approx(2 * out1[0][0, 1], rel=1e-12)   # the spring has grown
    assert out1[0][0, 1] < 0
    # open the contact: the history is dropped ...
    out3 = _call(pos + [[0, 0], [1e-4, 0]], vel, offs, start, R, hist=(out2[4], out2[5]),
                 **kw)
    assert len(out3[4]) == 0 and np.all(out3[0] == 0)
    # ... and a new contact starts from zero
    out4 = _call(pos, vel, offs, start, R, hist=(out3[4], out3[5]), **kw)
    np.testing.assert_array_equal(out4[5], out1[5])
    np.testing.assert_array_equal(out4[0], out1[0])


def test_history_rotates_with_the_contact():
    """Rotating a whole configuration (and its stored spring) rotates the forces."""
    offs, start, bound = _grains([DISC, DISC], R)
    d = 2 * R - 2e-5
    pos = np.array([[0, 0], [d, 0]])
    vel = np.array([[0, 1e-3], [0, 0]])
    out1 = _call(pos, vel, offs, start, R, dt=1e-6, alpha=0.0)
    # second step from a slightly rolled-over geometry
    pos2 = np.array([[0, 0], [d * math.cos(0.01), -d * math.sin(0.01)]])
    ref = _call(pos2, vel, offs, start, R, dt=1e-6, alpha=0.0, hist=(out1[4], out1[5]))
    phi = 0.7
    rot = np.array([[math.cos(phi), -math.sin(phi)], [math.sin(phi), math.cos(phi)]])
    hist_rot = (out1[4], out1[5] @ rot.T)
    out = _call(pos2 @ rot.T, vel @ rot.T, offs, start, R, dt=1e-6, alpha=0.0, hist=hist_rot)
    np.testing.assert_allclose(out[0], ref[0] @ rot.T, atol=1e-12 * np.abs(ref[0]).max())
    np.testing.assert_allclose(out[1], ref[1], atol=1e-12 * np.abs(ref[1]).max())
    # the stored spring is along the current tangent only
    n = (pos2[0] - pos2[1]) / np.linalg.norm(pos2[0] - pos2[1])
    assert abs(ref[5][0] @ n) < 1e-12 * np.abs(ref[5][0]).max()


# ----------------------------------------------------------------- dynamics (no fluid)
def _outline(n, outline):
    """shape_kind / shape_par for n disks of radius R (outline geometry) or clumps (None)."""
    if not outline:
        return {}
    return {"shape_kind": np.full(n, cg.DISK, np.int8), "shape_par": np.tile([R, 0.0, 0.0], (n, 1))}


def _head_on(e, v, r_s, clump, dt, mobile=None, outline=False):
    """Two discs approaching at +-v; returns (measured restitution, contact duration). outline:
    the disks' analytic outline gives the contact (else the clump discs)."""
    offs, start = pack_clumps([clump, clump])
    t_c = law.hertz_contact_time(M / 2, R / 2, E_STAR, 2 * v)
    gap0 = 0.2 * v * t_c
    pos = np.array([[-R - gap0 / 2, 0.0], [R + gap0 / 2, 0.0]])
    vel = np.array([[v, 0.0], [-v, 0.0]])
    if mobile is not None:
        vel[0] = 0.0
    out = simulate(pos, vel, [M, M], [INERTIA, INERTIA], [R, R], offs, start, r_s, dt,
                   t_end=gap0 / v + 4 * t_c, e=e, mu=MU, mobile=mobile, **_outline(2, outline))
    t = out["t"]
    gap = out["pos"][:, 1, 0] - out["pos"][:, 0, 0] - 2 * R
    inside = np.flatnonzero(gap < 0)
    i0, i1 = inside[0], inside[-1]
    assert i1 + 1 < len(t), "still in contact at the end"
    t_in = t[i0 - 1] + (t[i0] - t[i0 - 1]) * gap[i0 - 1] / (gap[i0 - 1] - gap[i0])
    t_out = t[i1] + (t[i1 + 1] - t[i1]) * gap[i1] / (gap[i1] - gap[i1 + 1])
    v_rel0 = vel[1, 0] - vel[0, 0]
    v_rel1 = out["vel"][-1, 1, 0] - out["vel"][-1, 0, 0]
    assert np.abs(out["omega"][-1]).max() < 1e-9
    return -v_rel1 / v_rel0, t_out - t_in


@pytest.mark.parametrize("outline", [False, True])
@pytest.mark.parametrize("e", [0.3, 0.6, 0.9])
def test_head_on_restitution_independent_of_speed(e, outline):
    speeds = (1e-3, 1e-2, 1e-1)                      # two decades
    dt = law.dt_dem(M / 2, R / 2, E_STAR, 2 * speeds[-1])   # 50 steps at the fastest impact
    measured = [_head_on(e, v, R, DISC, dt, outline=outline)[0] for v in speeds]
    for em in measured:
        assert em == pytest.approx(e, abs=0.01)
    assert max(measured) - min(measured) < 2e-3


@pytest.mark.parametrize("outline", [False, True])
def test_head_on_restitution_clump_of_discs(outline):
    """A real clump (discs of radius dp/2 on a ring) collides like the disc it represents, by its
    discs or by its outline."""
    r_s = DP / 2
    ring = ring_clump(R, r_s)
    for v in (1e-3, 1e-2):
        dt = law.dt_dem(M / 2, R / 2, E_STAR, 2 * v)
        e_m, _ = _head_on(0.6, v, r_s, ring, dt, outline=outline)
        assert e_m == pytest.approx(0.6, abs=0.01)


def test_restitution_against_fixed_grain_uses_mass_of_mobile_one():
    v = 1e-2
    dt = law.dt_dem(M, R / 2, E_STAR, 2 * v)
    e_m, _ = _head_on(0.6, v, R, DISC, dt, mobile=np.array([0, 1], np.int8))
    assert e_m == pytest.approx(0.6, abs=0.01)


@pytest.mark.parametrize("outline", [False, True])
def test_elastic_contact_duration_matches_hertz(outline):
    for v in (1e-3, 1e-1):
        t_c = law.hertz_contact_time(M / 2, R / 2, E_STAR, 2 * v)
        e_m, dur = _head_on(1.0, v, R, DISC, t_c / 50, outline=outline)
        assert e_m == pytest.approx(1.0, abs=1e-3)
        assert dur == pytest.approx(t_c, rel=0.02)


@pytest.mark.parametrize("outline", [False, True])
def test_disc_on_wall_restitution_and_wall_contact_time(outline):
    v = 0.02
    offs, start = pack_clumps([DISC])
    t_c = law.hertz_contact_time(M, R, E_STAR, v)
    planes = np.array([[0, 0, 0, 1, 0, 0]], float)
    out = simulate([[0, R + 0.1 * v * t_c]], [[0, -v]], [M], [INERTIA], [R], offs, start, R,
                   t_c / 100, t_end=3 * t_c, planes=planes, e=0.6, mu=MU, **_outline(1, outline))
    assert out["vel"][-1, 0, 1] / v == pytest.approx(0.6, abs=0.01)


@pytest.mark.parametrize("v_f", [law.DEFAULT_FRICTION_SPEED, 0.5])
def test_rolling_transition_on_wall(v_f):
    """Disc sliding on a wall under gravity (Coulomb): slip u = v + w R decays at 3 mu g, so
    t_roll = v0/(3 mu g) and v_roll = 2/3 v0 (I = M R^2/2). The tanh sigmoid delays the approach
    slightly; v0 = 5 m/s keeps tanh(8 u) ~ 1 for most of the slide. t_roll is where the slip falls
    to 1% of v0 (Coulomb: 0.99 t_roll). With the friction speed v_f of the sigmoid tanh(u / v_f)
    (0.125 m/s: the paper's tanh(8 u)), t = v_f ln(sinh(v0 / v_f) / sinh(0.01 v0 / v_f)) / (3 mu g)."""
    g, v0 = 9.81, 5.0
    offs, start = pack_clumps([DISC])
    k_n = law.normal_stiffness(E_STAR, R)
    d_eq = (M * g / k_n) ** (2 / 3)                     # static overlap: start at rest vertically
    planes = np.array([[0, 0, 0, 1, 0, 0]], float)
    t_roll = v0 / (3 * MU * g)
    out = simulate([[0, R - d_eq]], [[v0, 0]], [M], [INERTIA], [R], offs, start, R, 5e-5,
                   t_end=1.25 * t_roll, planes=planes, gravity=(0, -g), mu=MU, e=0.6,
                   record_every=2, friction_speed=v_f)
    t, v, w = out["t"], out["vel"][:, 0, 0], out["omega"][:, 0]
    slip = v + w * R
    assert np.all(np.diff(v) <= 1e-12) and np.all(np.diff(slip) <= 1e-12)   # friction slows it
    assert w[-1] < 0
    # a soft sigmoid (v_f = 0.5) reaches 1 % of v0 2 % earlier than the cap-only ODE says (the
    # cap is not all that sets the force at slips ~ 0.1 v_f): time its slide down to 10 %
    frac = 0.01 if v_f == law.DEFAULT_FRICTION_SPEED else 0.1
    k = int(np.argmax(slip < frac * v0))
    t_m = t[k - 1] + (t[k] - t[k - 1]) * (slip[k - 1] - frac * v0) / (slip[k - 1] - slip[k])
    if v_f == law.DEFAULT_FRICTION_SPEED:
        assert t_m == pytest.approx(0.99 * t_roll, rel=0.05)
    # and with the sigmoid: du/dt = -3 mu g tanh(u / v_f)
    t_tanh = v_f * (math.log(math.sinh(v0 / v_f)) - math.log(math.sinh(frac * v0 / v_f))) / (
        3 * MU * g)
    assert t_m == pytest.approx(t_tanh, rel=0.01)
    assert v[-1] == pytest.approx(2 / 3 * v0, rel=0.01)
    assert abs(out["pos"][-1, 0, 1] - (R - d_eq)) < 0.05 * d_eq          # stayed on the wall


def test_momentum_conserved_in_periodic_box():
    rng = np.random.default_rng(11)
    n, L = 30, 12 * R
    r_s = R / 4
    offs_list = [ring_clump(R, r_s, rng.uniform(0, 1)) for _ in range(n)]
    offs, start = pack_clumps(offs_list)
    # non-overlapping start on a jittered lattice, random velocities
    gx = np.arange(6) * 2 * R + R
    pos = np.array([(x, y) for x in gx for y in np.arange(5) * 2.2 * R]) + rng.uniform(
        -0.05 * R, 0.05 * R, (n, 2))
    vel = rng.normal(0, 0.05, (n, 2))
    mass = M * rng.uniform(0.7, 1.5, n)
    dt = suggest_dt(mass, np.full(n, R), E, NU, 0.5, walls=False)
    out = simulate(pos, vel, mass, 0.5 * mass * R * R, np.full(n, R), offs, start, r_s, dt,
                   n_steps=3000, omega=rng.normal(0, 20, n), period_x=L, e=0.6, mu=MU,
                   record_every=100)
    assert out["n_contacts"].sum() > 0
    p = (out["vel"] * mass[None, :, None]).sum(axis=1)
    scale = (np.abs(vel) * mass[:, None]).sum()
    assert np.abs(p - p[0]).max() < 1e-13 * scale
    # kinetic energy can only be dissipated
    ke = 0.5 * (mass[None, :] * (out["vel"] ** 2).sum(axis=2)).sum(axis=1) + 0.5 * (
        0.5 * mass * R * R * out["omega"] ** 2).sum(axis=1)
    assert ke[-1] < ke[0]

