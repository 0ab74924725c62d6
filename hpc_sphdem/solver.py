"""One rank's share of a WCSPH(-DEM) run: halo → cell lists → rates → symplectic update.

The solver owns the particles of its slab; grains (if any) are replicated on every rank and
advanced identically from forces summed with one Allreduce per evaluation (DESIGN.md).
"""
from __future__ import annotations

import math

import numpy as np
from mpi4py import MPI

from hpc_sphdem.kernels import cpu as _cpu_bits, host
from hpc_sphdem.particles import FLUID, GRAIN, WALL, ParticleSet
from hpc_sphdem.parallel.slabs import SlabDomain
from hpc_sphdem.sph import free_surface
from hpc_sphdem.sph.eos import sound_speed
from hpc_sphdem.timestep import step_limits


def lattice_laplacian_norm(h_factor, form="central"):
    """Factor that makes the laminar term exact for a quadratic field on the initial lattice.

    The Lo & Shao / Morris operator underestimates the Laplacian on a square lattice: by 2 % at
    h = 1.7 dp (1.3 % from the eta^2 = 0.01 h^2 regulariser, the rest from the lattice sum),
    which shows up as a 1.3 % too-fast Poiseuille flow at dp = L/40. We divide it out once.
    """
    from hpc_sphdem.sph.formulas import wendland_f

    h = float(h_factor)
    n = int(math.ceil(2 * h)) + 1
    idx = np.arange(-n, n + 1, dtype=float)
    X, Y = np.meshgrid(idx, idx)
    x, y = X.ravel(), Y.ravel()
    r2 = x * x + y * y
    keep = (r2 > 0) & (r2 < 4 * h * h)
    y, r2 = y[keep], r2[keep]
    f = np.array([wendland_f(math.sqrt(v), h) for v in r2])
    eta2 = 0.01 * h * h
    if form == "lo_shao":
        lap = np.sum(2.0 * f * r2 / (r2 + eta2) * (0.0 - y * y))  # discrete Laplacian of y^2 at 0
        return 2.0 / lap
    # central form on u = (y^2, 0) (divergence-free, Laplacian 2): x_ij = -x_j, v_ij = (-y^2, 0)
    x = X.ravel()[keep]
    dot = (-y * y) * (-x)
    op = np.sum(dot * (-x) * f / (r2 + eta2))
    return 2.0 / op


def _bits(src, table):
    """The OR of the bits of module src named in table, (condition, name), whose condition holds
    (only those are looked up: kernels.cuda has no FREE_SURFACE)."""
    f = 0
    for on, name in table:
        if on:
            f |= getattr(src, name)
    return f


def surface_tables(scene, phys):
    """The pairwise continuation's (depth, nx, ny, curvature) of every particle by global id: a
    wall particle's depth under its plane and the plane's normal (lab frame; curvature 0), a
    grain particle's under its outline with the outline's normal (body frame: the solver turns
    it with the grain) and signed curvature at the nearest outline point; 0 on fluid rows, on
    free-slip walls and on the solids whose continuation is the mirror (sph.wall_continuation,
    sph.grain_continuation). Dense by global id, on every rank (32 B a particle): particles
    migrate, their ids stay."""
    from hpc_sphdem.geometry.surface import plane_depth

    p = ParticleSet.concat(scene.particles)  # gid = row, as Simulation numbers them
    kind, body = p.kind, p.body
    depth = np.zeros(len(p))
    nx = np.zeros(len(p))
    ny = np.zeros(len(p))
    curv = np.zeros(len(p))
    for w, wall in enumerate(scene.walls):
        if getattr(wall, "slip", False) or not phys.pairwise_walls:
            continue
        rows = np.flatnonzero((kind == WALL) & (body == w))
        depth[rows] = plane_depth(p.x[rows], p.y[rows], wall.point, wall.normal)
        nx[rows], ny[rows] = wall.normal
    if phys.pairwise_grains:
        rows = np.flatnonzero(kind == GRAIN)
        depth[rows], nx[rows], ny[rows], curv[rows] = scene.grains.surface_geometry(
            body[rows], p.bx[rows], p.by[rows], scene.dp)
        # a grain particle on its outline continues the fluid's velocity to its own (depth 0
        # would hand it back to the mirror)
        depth[rows] = np.maximum(depth[rows], 1e-6 * scene.dp)
    return depth, nx, ny, curv


class Physics:
    """Everything the kernels need, derived once from the resolved config and the scene."""

    def __init__(self, cfg, scene):
        sph = cfg["sph"]
        self.dp = scene.dp
        self.h = sph["h_factor"] * scene.dp
        self.rho0 = cfg["fluid"]["rho0"]
        self.nu = cfg["fluid"]["nu"]
        self.gamma = 7.0
        gs = scene.grains
        self.grains = gs is not None and gs.n > 0
        self.dem = self.grains and bool(gs.dem.get("enabled", True))
        self.c0 = sound_speed(sph, scene.v_max, h=self.h, nu=self.nu)
        self.bcoeff = self.c0 ** 2 * self.rho0 / self.gamma
        self.cfl = sph["cfl"]
        self.viscous_dt_factor = sph["viscous_dt_factor"]
        self.delta = sph["delta"] if sph["density_diffusion"] else 0.0
        self.g = np.asarray(scene.body_force, dtype=float)
        self.eta2 = 0.01 * self.h * self.h
        self.shifting = sph["shifting"]
        self.shifting_A = sph["shifting_A"]
        self.wall_backstop = sph["wall_backstop"]
        self.grain_backstop = bool(sph["grain_backstop"]) and self.grains
        self.free_surface = bool(getattr(scene, "free_surface", False))
        # the pair forces' moments: grain stresslets at the pair midpoint (Eq. 22) and the
        # fluid's share of the stress, which the scene's diagnostics read
        self.stresslet = bool(getattr(scene, "stresslet", False))
        self.sps = sph["sps"]
        self.dt_fixed = cfg["time"]["dt"]
        self.hydrostatic = bool(scene.hydrostatic)
        self.viscosity = sph["viscosity"]
        if sph["viscosity_normalisation"]:
            self.visc_norm_ls = lattice_laplacian_norm(sph["h_factor"], "lo_shao")
            self.visc_norm_c = lattice_laplacian_norm(sph["h_factor"], "central")
        else:  # the continuum constants: 1 for Lo & Shao, xi = 2 (d + 2) = 8 for the central form
            self.visc_norm_ls, self.visc_norm_c = 1.0, 8.0
        # P_NU: the fluid-fluid form's (Lo & Shao unless all-central); P_NU_C: the central form's
        self.visc_norm = self.visc_norm_c if self.viscosity == "central" else self.visc_norm_ls
        self.spin = self.viscosity == "spin"
        if self.spin:
            # twice Lo & Shao's coefficient: on the strain alone it must give 2 mu E, and in the
            # bulk, spins at half the vorticity, it is nu lap v (sph/formulas.py)
            self.visc_norm = 2.0 * self.visc_norm_ls
        # a fluid particle's spin inertia over its mass: the spins relax at 4 nu / l^2, which
        # at l = h is 4 kappa = 0.5 per step at the viscous limit kappa = 0.125
        self.spin_l2 = self.h * self.h
        # the central form's lattice sum on the initial lattice (M_i of kernels.cpu.shear_moment
        # there); a free surface truncates M_i, which is not a lattice effect: no local factor
        self.local_norm = bool(sph.get("local_viscosity_normalisation", False)
                               and sph["viscosity_normalisation"]
                               and self.viscosity not in ("lo_shao", "spin")
                               and not self.free_surface)
        if self.viscosity == "mixed" and not self.grains:
            self.local_norm = False  # no pair takes the central form (see flags)
        self.shear_moment0 = 2.0 / self.visc_norm_c
        # the pairwise continuation needs a surface: plane walls (free-slip ones keep their
        # mirror) or grains
        self.pairwise_walls = (sph["wall_continuation"] == "pairwise"
                               and any(not getattr(w, "slip", False) for w in scene.walls))
        self.pairwise_grains = sph["grain_continuation"] == "pairwise" and self.grains
        self.pairwise = self.pairwise_walls or self.pairwise_grains

    def params(self, k):
        p = k.empty_params()
        p[k.P_H] = self.h
        p[k.P_NU] = self.nu * self.visc_norm
        p[k.P_NU_C] = self.nu * self.visc_norm_c
        p[k.P_ETA2] = self.eta2
        p[k.P_RHO0] = self.rho0
        p[k.P_C0] = self.c0
        p[k.P_DELTA] = self.delta
        p[k.P_GX], p[k.P_GY] = self.g
        p[k.P_BCOEFF] = self.bcoeff
        p[k.P_GAMMA] = self.gamma
        p[k.P_CS_DP2] = (0.12 * self.dp) ** 2
        p[k.P_CI_DP2] = 0.0066 * self.dp ** 2
        return p

    def flags(self, k):
        """The term bits of backend k's kernels for these physics, and the solver-only bits."""
        diffusion = self.delta > 0
        terms = ((diffusion, "DENSITY_DIFFUSION"),
                 (diffusion and self.hydrostatic, "HYDROSTATIC_DIFFUSION"),
                 (self.sps, "SPS"),
                 (self.shifting, "SHIFTING"),
                 (self.viscosity == "lo_shao", "LO_SHAO"),
                 (self.viscosity == "spin", "SPIN_VISCOSITY"),
                 # without grain particles every pair takes the Lo & Shao form: the same numbers
                 # from the variant without the per-pair grain test
                 (self.viscosity == "mixed", "MIXED_VISCOSITY" if self.grains else "LO_SHAO"),
                 (self.local_norm, "LOCAL_VISC_NORM"),
                 (self.pairwise, "PAIRWISE_WALL"),
                 (self.free_surface, "FREE_SURFACE"))
        # solver-only bits (kernels.cpu.SOLVER_ONLY_BITS): the same on every backend
        solver_only = ((self.grains, "GRAINS"),
                       (self.grains and self.dem, "DEM"),
                       (np.any(self.g != 0.0), "GRAVITY"),
                       (self.stresslet, "PAIR_MOMENTS"))
        return _bits(k, terms) | _bits(_cpu_bits, solver_only)


class Rates:
    """Result of one evaluation, in owned-particle order."""

    __slots__ = ("ax", "ay", "drho", "gcx", "gcy", "vsig", "wall_force", "fmax", "divr", "dspin")


class Solver:
    def __init__(self, cfg, scene, arch, timers=None):
        self.cfg = cfg
        self.scene = scene
        self.arch = arch
        self.k = arch.kernels
        self.comm = arch.comm
        self.phys = Physics(cfg, scene)
        self.params = self.phys.params(self.k)
        self.flags = self.phys.flags(self.k)
        self.timers = timers if timers is not None else {}
        x0, x1, _, _ = scene.box
        # + a quarter dp: in the half step a particle may stray v dt/2 outside its slab and must
        # still find every neighbour inside its support
        self.halo_width = 2.0 * self.phys.h + scene.contact_range + 0.25 * scene.dp
        self.domain = SlabDomain(self.comm, x0, x1, scene.periodic_x, self.halo_width)
        self.n_walls = len(scene.walls)
        self.wall_vel = np.array([w.velocity for w in scene.walls], dtype=float).reshape(-1, 2)
        slip = [i for i, w in enumerate(scene.walls) if getattr(w, "slip", False)]
        self.slip_walls = np.array(slip, np.int32) if slip else None
        self.wall_normal = np.array([w.normal for w in scene.walls], dtype=float).reshape(-1, 2)
        # [px, py, nx, ny] of each wall: the backstop's planes (sph/formulas.py: wall_backstop)
        self.wall_planes = np.array([[*w.point, *w.normal] for w in scene.walls],
                                    dtype=float).reshape(-1, 4)
        self.grains = scene.grains  # None for a pure-fluid scene: no grain code runs at all
        # by global id (the pairwise continuation only): see surface_tables
        self.surface = surface_tables(scene, self.phys) if self.phys.pairwise else None
        self.t = 0.0
        self.step = 0
        self.dt = 0.0
        self.n_sub = 1  # DEM sub-steps of the current step (dem.substeps)
        # PAIR_MOMENTS: compute the pair forces' moments in this step's evaluations
        # (Simulation.run keeps it to the steps that end in a timeseries row: 1/20 of the cost)
        self.stresslet_due = True
        self.pair_moment = None  # (n x 4) pair-force moments of the last evaluation that had them
        self.fluid_virial = None  # their sum over this rank's fluid rows [xx, xy, yx, yy]
        self.rates = None
        self.half_rates = None
        self.moments_tn = None  # the local normalisation's M_i at t_n, owned order (reused at t_n+1/2)
        self.n_escaped = 0  # fluid dropped on leaving the box (free surface only), this rank
        self.mass_escaped = 0.0

    # -- set-up -----------------------------------------------------------------------------
    def distribute(self, particles: ParticleSet):
        """Keep the particles of this rank's slab (every rank built the same global set)."""
        x = self.domain.wrap(particles.x.copy())
        lo, hi = self.domain.lo, self.domain.hi
        last = self.domain.rank == self.domain.size - 1
        mine = (x >= lo) & ((x < hi) | (last & (x <= hi)))
        self.p = ParticleSet({k: v[mine] for k, v in particles.a.items()})
        self.p.a["x"] = self.domain.wrap(self.p.x.copy())
        self.has_fluid = bool(np.any(particles.kind == FLUID))
        # of the global set, so every rank takes the same branch (the solids' halo refresh is an
        # exchange with the neighbours)
        self.has_solids = bool(np.any(particles.kind != FLUID))

    # -- one evaluation ---------------------------------------------------------------------
    def evaluate(self, t, half_step=False):
        k = self.k
        a = self.p.a
        n = len(self.p)
        ph_spin = self.phys.spin
        halo = self.domain.make_halo(a["x"])
        x = halo.combine(a["x"], shift=True)
        y = halo.combine(a["y"])
        vx = halo.combine(a["vx"])
        vy = halo.combine(a["vy"])
        rho = halo.combine(a["rho"])
        kind = halo.combine(a["kind"])
        mass = halo.combine(a["mass"])
        vol = halo.combine(a["vol"])
        body = halo.combine(a["body"])
        spin = halo.combine(a["spin"]) if ph_spin else None
        acc_sx, acc_sy, omega_s = self.solid_accelerations(halo, kind, body, x, y)

        # cell lists: cells of one kernel support over the combined (owned + halo) box
        cs = 2.0 * self.phys.h
        x_lo, x_hi, y_lo, y_hi = host.extent(x, y)
        x0 = x_lo - 1e-9 * cs if len(x) else 0.0
        y0 = y_lo - 1e-9 * cs if len(y) else 0.0
        ncx = max(1, int((x_hi - x0) / cs) + 1) if len(x) else 1
        ncy = max(1, int((y_hi - y0) / cs) + 1) if len(y) else 1
        if ncx * ncy > 8 * max(len(x), 1) + 1024:
            # a few particles spread far apart (grains with no fluid): coarser cells are enough
            cs = max(cs, math.sqrt((x_hi - x0 + cs) * (y_hi - y0 + cs) / max(len(x), 1)))
            ncx = max(1, int((x_hi - x0) / cs) + 1)
            ncy = max(1, int((y_hi - y0) / cs) + 1)
        nt = halo.n_total
        cell = np.empty(nt, np.int64)
        start = np.empty(ncx * ncy + 1, np.int64)
        perm = np.empty(nt, np.int64)
        k.cell_sort(x, y, x0, y0, 1.0 / cs, ncx, ncy, cell, start, perm)
        ph = self.phys
        S = {nm: np.empty(nt, arr.dtype) for nm, arr in (
            ("x", x), ("y", y), ("vx", vx), ("vy", vy), ("rho", rho), ("kind", kind),
            ("mass", mass), ("vol", vol), ("cell", cell))}
        S["own"] = np.empty(nt, np.int8)  # sort_fields sets it
        p_s = np.empty(nt)
        host.sort_fields(perm, n, x, y, vx, vy, rho, kind, mass, vol, cell, ph.rho0, ph.bcoeff,
                         ph.gamma, S["x"], S["y"], S["vx"], S["vy"], S["rho"], S["kind"],
                         S["mass"], S["vol"], S["own"], S["cell"], p_s)
        if self.grains is not None:
            S.update(ax_s=acc_sx[perm], ay_s=acc_sy[perm], omega_s=omega_s[perm])
        else:  # zeros in any order
            S.update(ax_s=acc_sx, ay_s=acc_sy, omega_s=omega_s)
        pe = np.empty(nt)
        vex = np.empty(nt)
        vey = np.empty(nt)
        solid_any = self.has_solids
        if solid_any:
            k.extrapolate_solids(S["x"], S["y"], S["vx"], S["vy"], S["rho"], p_s, S["kind"], S["own"],
                                 S["ax_s"], S["ay_s"], S["omega_s"], S["cell"], start, ncx, ncy, self.params,
                                 pe, vex, vey)
            # halo solids need the values their owners computed
            for arr in (pe, vex, vey):
                comb = np.empty(nt)
                comb[perm] = arr
                halo.refresh(comb)
                arr[:] = comb[perm]
            if self.slip_walls is not None:
                self._slip(S, body[perm], vex, vey)
            if ph.free_surface:
                # a grain at a waterline or under a thin jet extrapolates from a few stretched,
                # negative-pressure particles and pulls them through its surface (D/25 water
                # entry: inside the disk 12 ms after impact): there grains only push. Walls keep
                # their suction: above a still pool it is the hydrostatic field that holds the
                # contact line (clipped, a still pool rings at 2-4e-2 sqrt(gH) instead of 1e-2)
                np.maximum(pe, 0.0, out=pe, where=S["kind"] == GRAIN)
            host.solid_density(S["kind"], pe, S["vol"], ph.rho0, ph.bcoeff, ph.gamma, S["rho"],
                               S["mass"])
        else:
            pe[:] = p_s
            vex[:] = S["vx"]
            vey[:] = S["vy"]
        txx = np.zeros(1)
        txy = txx
        tyy = txx
        if ph.sps:
            txx, txy, tyy = np.empty(nt), np.empty(nt), np.empty(nt)
            k.velocity_gradient_sps(S["x"], S["y"], S["vx"], S["vy"], S["rho"], S["mass"], S["kind"],
                                    S["own"], S["cell"], start, ncx, ncy, self.params, txx, txy, tyy)
            for arr in (txx, txy, tyy):
                comb = np.empty(nt)
                comb[perm] = arr
                halo.refresh(comb)
                arr[:] = comb[perm]
        ax = np.empty(nt)
        ay = np.empty(nt)
        drho = np.empty(nt)
        gcx = np.empty(nt)  # fluid_rates writes every row
        gcy = np.empty(nt)
        vsig = np.empty(nt)
        vol_s = S["mass"] / S["rho"]
        spin_s = dspin = None
        if ph_spin:
            dspin = np.empty(nt)
            spin_s = np.empty(nt)
            spin_sorted = spin[perm]
            slip = np.zeros(0, np.int8)
            if self.slip_walls is not None:
                slip = ((S["kind"] == WALL) & np.isin(body[perm], self.slip_walls)).astype(np.int8)
            k.extrapolate_spin(S["x"], S["y"], spin_sorted, S["kind"], S["own"], S["cell"], start,
                               ncx, ncy, self.params, slip, spin_s)
            if solid_any:
                comb = np.empty(nt)
                comb[perm] = spin_s
                halo.refresh(comb)  # halo solids: their owners' extrapolation
                spin_s = comb[perm]
        params = self.params
        if ph.local_norm:
            params = np.concatenate([self.params, self.local_viscosity_factors(
                S, vol_s, start, ncx, ncy, perm, halo, reuse=half_step)])
        if ph.pairwise:
            params = np.concatenate([params, self.surface_rows(halo.combine(a["gid"])[perm],
                                                               S["kind"], body[perm])])
        spin_args = (spin_s, dspin) if ph_spin else ()
        k.fluid_rates(S["x"], S["y"], S["vx"], S["vy"], vex, vey, S["rho"], pe, S["mass"], vol_s,
                      S["kind"], S["own"], S["cell"], start, ncx, ncy, params, self.flags, txx,
                      txy, tyy, ax, ay, drho, gcx, gcy, vsig, *spin_args)
        backstop = np.zeros((max(self.n_walls, 1), 2))
        if self.n_walls and self.has_fluid and ph.wall_backstop:
            host.wall_backstop(S["kind"], S["own"], S["x"], S["y"], S["mass"], self.wall_planes,
                               self.scene.dp, ph.c0 * ph.c0, ax, ay, backstop)
        self.grain_backstop_sums = None
        g = self.grains
        if ph.grain_backstop and self.has_fluid and getattr(g, "outline_r", None) is not None:
            self.grain_backstop_sums = np.zeros((g.n, 7))
            host.grain_backstop(S["kind"], S["own"], S["x"], S["y"], S["mass"], g.pos, g.angle,
                                g.shape_centre, g.bound_radius, g.outline_r, float(g.period_x),
                                self.scene.dp, ph.c0 * ph.c0, ax, ay, self.grain_backstop_sums)
        # back to owned order: sorted row s holds combined row perm[s]
        r = Rates()
        r.ax = np.empty(n)
        r.ay = np.empty(n)
        r.drho = np.empty(n)
        r.gcx = np.empty(n)
        r.gcy = np.empty(n)
        r.vsig = np.empty(n)
        r.divr = None
        r.dspin = None
        self.solid_torque = None
        if ph_spin:
            owned_rows = perm < n
            r.dspin = np.empty(n)
            r.dspin[perm[owned_rows]] = dspin[owned_rows]
            # a solid row's spin torque (its SPH mass x rate) goes to its body (grains.partial_sums)
            tq = np.where(S["kind"] != FLUID, dspin * S["mass"], 0.0)
            self.solid_torque = np.empty(n)
            self.solid_torque[perm[owned_rows]] = tq[owned_rows]
        # solids: force = SPH mass x acceleration exerted by the fluid
        self.solid_fx = np.empty(n)
        self.solid_fy = np.empty(n)
        self.p_solid = np.empty(n)
        fmax = host.owned_rates(perm, n, ax, ay, drho, gcx, gcy, vsig, S["kind"], S["mass"], pe,
                                ph.g[0], ph.g[1], r.ax, r.ay, r.drho, r.gcx, r.gcy, r.vsig,
                                self.solid_fx, self.solid_fy, self.p_solid)
        if ph.free_surface and ph.shifting:
            from hpc_sphdem.kernels import cpu

            # host arrays here, so the CPU kernel serves a backend that has no own version
            divr_s = np.empty(nt)
            getattr(k, "surface_divergence", cpu.surface_divergence)(
                S["x"], S["y"], vol_s, S["kind"], S["own"], S["cell"], start, ncx, ncy, self.params,
                divr_s)
            owned_rows = perm < n
            r.divr = np.empty(n)
            r.divr[perm[owned_rows]] = divr_s[owned_rows]
        self.pair_moment = None
        self.fluid_virial = None
        if self.flags & _cpu_bits.PAIR_MOMENTS and self.stresslet_due:
            self.pair_moment = self.pair_moments(S, vex, vey, spin_s, pe, vol_s, start, ncx, ncy,
                                                 params, perm, n)
            # summed now: the rows are in this evaluation's owned order until the step migrates
            self.fluid_virial = self.pair_moment[a["kind"] == FLUID].sum(axis=0)
        # wall forces (fluid on wall), one row per wall: (Fx, Fy)
        wf = np.zeros((max(self.n_walls, 1), 2))
        if self.n_walls:
            host.wall_force_sums(a["kind"], a["body"], self.solid_fx, self.solid_fy, wf)
            wf += backstop
        r.wall_force = wf
        r.vsig = r.vsig if n else np.zeros(1)
        r.fmax = fmax
        self.rates = r
        return r

    def pair_moments(self, S, vex, vey, spin_s, pe, vol_s, start, ncx, ncy, params, perm, n):
        """Owned rows' (n x 4) pair-force moments (kernels.cpu.pair_moments): on grain rows the
        midpoint correction of the stresslet, which GrainSet.partial_sums adds to r (x) f; on
        fluid rows the fluid's share of the stress (fluid_virial)."""
        nt = len(perm)
        m = [np.empty(nt) for _ in range(4)]
        # host arrays here, so the CPU kernel serves a backend that has no own version
        getattr(self.k, "pair_moments", _cpu_bits.pair_moments)(
            S["x"], S["y"], S["vx"], S["vy"], vex, vey, spin_s if spin_s is not None else vex,
            S["rho"], pe, S["mass"], vol_s, S["kind"],
            S["own"], S["cell"], start, ncx, ncy, params, self.flags, *m)
        out = np.empty((n, 4))
        owned_rows = perm < n
        for c in range(4):
            out[perm[owned_rows], c] = m[c][owned_rows]
        return out

    def surface_rows(self, gid_s, kind_s, body_s):
        """The pairwise continuation's block of params (kernels/rows.py: surface_geometry): the
        depth, the lab-frame outward normal's x and y, and the surface's curvature, of every
        sorted row."""
        depth, nbx, nby, curv = (t[gid_s] for t in self.surface)
        nx, ny = nbx.copy(), nby.copy()
        if self.grains is not None:
            g = kind_s == GRAIN
            ang = self.grains.angle[body_s[g]]
            c, s = np.cos(ang), np.sin(ang)
            nx[g] = c * nbx[g] - s * nby[g]
            ny[g] = s * nbx[g] + c * nby[g]
        return np.concatenate([depth, nx, ny, curv])

    def _slip(self, S, body_s, vex, vey):
        """Free-slip walls: the viscous velocity of their particles keeps Adami's mirrored normal
        part (no penetration) but takes the fluid's own tangential velocity (no shear)."""
        m = (S["kind"] == WALL) & np.isin(body_s, self.slip_walls)
        if not m.any():
            return
        b = body_s[m]
        tx, ty = -self.wall_normal[b, 1], self.wall_normal[b, 0]
        # v_e = 2 v_w - v~ for a wall, so (v~ - v_e) . t = 2 (v_w - v_e) . t
        d = 2.0 * ((S["vx"][m] - vex[m]) * tx + (S["vy"][m] - vey[m]) * ty)
        vex[m] += d * tx
        vey[m] += d * ty

    def local_viscosity_factors(self, S, vol_s, start, ncx, ncy, perm, halo, reuse=False):
        """c_i = S0 / M_i per sorted row (sph.local_viscosity_normalisation).

        The central form's shear stress is the lattice sum M_i, which carries the cos(4 theta)
        harmonic that a square lattice aliases: as rows of a sheared fluid slide over each other
        it grows by up to 4.4 % (half a spacing), 2.2 % on average. Dividing each pair by the
        mean of its two rows' M_i / S0 keeps the stress exact whatever the offset, and keeps the
        pair force central (no torque on a turning grain). Clipped to +-20 %: a row whose
        support is not full (none in closed cells) is not a lattice effect.

        ``reuse`` (the half-step evaluation): the owned rows' M_i of this step's t_n evaluation
        instead of a new pass. M_i changes as rows slide past each other, by 4.4 % over half a
        spacing; in half a step they move ~0.02 dp (Mach <= 0.1, C = 0.2), so the lag is far
        below the effect corrected, and the pass was a third of the pair loop's cost.
        """
        from hpc_sphdem.kernels import cpu

        nt = len(vol_s)
        n = len(self.p)
        comb = np.empty(nt)
        if reuse and self.moments_tn is not None and len(self.moments_tn) == n:
            comb[:n] = self.moments_tn
        else:
            m4 = np.empty(nt)
            # host arrays here, so the CPU kernel serves a backend that has no own version
            getattr(self.k, "shear_moment", cpu.shear_moment)(
                S["x"], S["y"], vol_s, S["own"], S["cell"], start, ncx, ncy, self.params, m4)
            comb[perm] = m4
            self.moments_tn = comb[:n].copy()
        halo.refresh(comb)  # halo rows need their owners' full-support sums
        m4 = comb[perm]
        c = np.ones(nt)
        ok = m4 > 0.0
        c[ok] = np.clip(self.phys.shear_moment0 / m4[ok], 0.8, 1.25)
        return c

    def solid_accelerations(self, halo, kind, body, x, y):
        """Acceleration of each solid particle, for the Adami pressure extrapolation."""
        nt = halo.n_total
        ax = np.zeros(nt)
        ay = np.zeros(nt)
        om = np.zeros(nt)
        if self.grains is not None:
            self.grains.particle_accelerations(kind, body, x, y, ax, ay)
            g = kind == GRAIN
            om[g] = self.grains.omega[body[g]]
        return ax, ay, om

    # -- reductions -------------------------------------------------------------------------
    def allreduce_min(self, v):
        return self.comm.allreduce(v, op=MPI.MIN) if self.comm.Get_size() > 1 else v

    def allreduce_max(self, v):
        return self.comm.allreduce(v, op=MPI.MAX) if self.comm.Get_size() > 1 else v

    def allreduce_sum(self, arr):
        arr = np.ascontiguousarray(arr, dtype=float)
        if self.comm.Get_size() > 1:
            self.comm.Allreduce(MPI.IN_PLACE, arr, op=MPI.SUM)
        return arr

    # -- time step --------------------------------------------------------------------------
    def compute_dt(self, r: Rates):
        ph = self.phys
        if ph.dt_fixed is not None:
            return ph.dt_fixed
        fmax = self.allreduce_max(r.fmax)
        vs = self.allreduce_max(float(r.vsig.max()) if len(r.vsig) else 0.0)
        dt_dem, substeps = math.inf, 1
        if self.grains is not None:
            dt_dem, substeps = self.grains.dt_limit(), self.grains.dem.get("substeps", 1)
        # kept for the benchmarks (which limit bound) and the campaign estimate's test
        self.dt_limits = step_limits(ph.h, ph.c0, ph.nu, fmax, vs, ph.viscous_dt_factor, dt_dem,
                                     substeps, fluid=self.has_fluid)
        return self.dt_limits.dt(ph.cfl)

    # -- symplectic step --------------------------------------------------------------------
    def start_step(self):
        """The rates at t_n (evaluated unless a diagnostic already did), this step's dt and its
        rigid-body sub-step count (self.dt, self.n_sub): the start both solvers share."""
        if self.rates is None:
            # no pair moments at t_n: every reader (the grains' stresslets, the fluid's share)
            # takes the half step's, which overwrite these before anything reads them
            due, self.stresslet_due = self.stresslet_due, False
            try:
                self.evaluate(self.t)
                if self.grains is not None:
                    # predictor contact forces: spring increment over half the last step, not kept
                    self.grains.absorb(self, self.rates, commit=False, dt_hist=0.5 * self.dt)
            finally:
                self.stresslet_due = due
        r0 = self.rates
        dt = self.compute_dt(r0)
        self.dt = dt
        self.n_sub = self.grains.substeps_for(dt, self.grains.dt_limit()) if self.grains is not None else 1
        return r0, dt

    def advance(self):
        """One symplectic (position-Verlet) step, EQUATIONS.md 'Time stepping'."""
        a = self.p.a
        r0, dt = self.start_step()
        fluid = a["kind"] == FLUID
        g = self.phys.g
        n = len(self.p)
        # the state at t_n, kept for the corrector
        x_n, y_n, vx_n, vy_n, rho_n = (np.empty(n) for _ in range(5))
        # half step
        hd = 0.5 * dt
        host.half_step(a["kind"], a["x"], a["y"], a["vx"], a["vy"], a["rho"], r0.ax, r0.ay,
                       r0.drho, g[0], g[1], hd, x_n, y_n, vx_n, vy_n, rho_n)
        if self.grains is not None:
            self.grains.half_step(self, hd)
        spin_n = None
        if self.phys.spin:
            spin_n = a["spin"].copy()
            a["spin"] += (hd / self.phys.spin_l2) * np.where(fluid, r0.dspin, 0.0)
        # no wrap here: an owned particle that crossed the periodic seam in the half step must
        # stay next to its neighbours on this rank (the halo sends it shifted); migrate() wraps
        r = self.evaluate(self.t + hd, half_step=True)
        self.half_rates = r
        if self.grains is not None:
            self.grains.absorb(self, r, commit=True, dt_hist=dt, contacts=self.n_sub == 1)
        # full step
        host.full_step(a["kind"], a["x"], a["y"], a["vx"], a["vy"], a["rho"], r.ax, r.ay, r.drho,
                       g[0], g[1], dt, x_n, y_n, vx_n, vy_n, rho_n)
        if spin_n is not None:
            a["spin"][:] = spin_n + (dt / self.phys.spin_l2) * np.where(fluid, r.dspin, 0.0)
        if self.phys.shifting:
            speed = np.hypot(a["vx"], a["vy"])
            coef = -self.phys.shifting_A * self.phys.h * speed * dt * fluid
            sx = coef * r.gcx
            sy = coef * r.gcy
            if r.divr is not None:
                sx, sy = free_surface.tangential_shift(sx, sy, r.gcx, r.gcy, r.divr)
            a["x"] += sx
            a["y"] += sy
        if self.grains is not None:
            self.grains.full_step(self, dt, self.n_sub, r)
        self.t += dt
        self.step += 1
        self.rates = None
        # the solids' extrapolated pressure (snapshot field "p") travels with its particles
        fields = dict(self.p.a, p_solid=self.p_solid)
        if self.phys.free_surface:
            gone = free_surface.escaped(fields, self.scene.box)
            if gone.any():
                self.n_escaped += int(gone.sum())
                self.mass_escaped += float(fields["mass"][gone].sum())
                fields = {nm: v[~gone] for nm, v in fields.items()}
        fields = self.domain.migrate(fields)
        self.p_solid = fields.pop("p_solid")
        self.p.replace(fields)
        rb = self.cfg["backend"]["rebalance_every"]
        if rb and self.step % rb == 0 and self.domain.size > 1:
            if self.domain.rebalance(self.p.x):
                fields = self.domain.migrate(dict(self.p.a, p_solid=self.p_solid))
                self.p_solid = fields.pop("p_solid")
                self.p.replace(fields)
        return dt

    def last_rates(self):
        return self.rates
