"""GrainSet: rigid grains made of SPH particles, replicated on every rank (DESIGN.md).

Each grain is the set of lattice particles inside its shape (paper Fig. 1, Eq. 3 treats them as
ordinary SPH neighbours; here they carry the Adami no-slip extrapolation of the fluid around
them). The rigid body (Eqs. 6-7) moves with the force and torque summed from its particles plus
gravity plus the DEM contacts, integrated in the same symplectic step as the fluid.

Every rank holds every grain's state and advances it identically: per evaluation the ranks sum
their partial hydrodynamic forces, torques and stresslets with one Allreduce. DEM contacts need
only the replicated grain state, so every rank computes all of them (the same numbers on every
rank, no history to migrate) instead of the owner rule of DESIGN.md: the contact work is
O(grains), far below the fluid work, and it removes a second reduction.
"""
from __future__ import annotations

import math

import numpy as np

from hpc_sphdem.geometry.shapes import radial_outline
from hpc_sphdem.particles import GRAIN
# dem.substeps: auto never cuts a fluid step into more DEM steps than this; beyond it the fluid
# step itself is shortened (contacts that stiff are better served by a smaller dt)
from hpc_sphdem.timestep import MAX_AUTO_SUBSTEPS

FREE, FIXED, PRESCRIBED = 1, 0, 2


def _rot(theta):
    c, s = math.cos(theta), math.sin(theta)
    return np.array([[c, -s], [s, c]])


def no_stresslet_unless_due(solver, buf):
    """NaN stresslets on the steps that skip the midpoint moments (Solver.stresslet_due): the
    particle-point sum alone is biased low by up to 20 % of mu_r - 1, so it is never passed on."""
    from hpc_sphdem.kernels.cpu import PAIR_MOMENTS

    if solver.flags & PAIR_MOMENTS and not getattr(solver, "stresslet_due", True):
        buf[:, 3:7] = np.nan
    return buf


class GrainSet:
    """State of n rigid grains; arrays indexed by grain id."""

    def __init__(self, pos, angle, mass, inertia, radius_eq, bound_radius, motion, sphere_offsets,
                 sphere_start, r_s, planes, period_x, x0, dem, gravity, vel=None, omega=None,
                 shape_names=None, area=None, shape_kind=None, shape_par=None):
        n = len(pos)
        self.n = n
        self.pos = np.asarray(pos, float).reshape(n, 2).copy()
        self.angle = np.asarray(angle, float).copy()
        self.vel = np.zeros((n, 2)) if vel is None else np.asarray(vel, float).reshape(n, 2).copy()
        self.omega = np.zeros(n) if omega is None else np.asarray(omega, float).copy()
        self.acc = np.zeros((n, 2))
        self.alpha = np.zeros(n)
        self.mass = np.asarray(mass, float)
        self.inertia = np.asarray(inertia, float)
        self.radius_eq = np.asarray(radius_eq, float)
        self.bound_radius = np.asarray(bound_radius, float)
        self.motion = np.asarray(motion, np.int8)
        self.mobile = (self.motion == FREE).astype(np.int8)
        self.prescribed_vel = self.vel.copy()
        self.prescribed_omega = self.omega.copy()
        self.sphere_offsets = np.ascontiguousarray(sphere_offsets, float)
        self.sphere_start = np.ascontiguousarray(sphere_start, np.int64)
        self.r_s = float(r_s)
        # the analytic outlines the contacts use (dem.contact_geometry); none given: clump discs
        from hpc_sphdem.dem.contact_geometry import CLUMP

        self.shape_kind = (np.full(n, CLUMP, np.int8) if shape_kind is None
                           else np.ascontiguousarray(shape_kind, np.int8).reshape(n))
        self.shape_par = (np.zeros((n, 5)) if shape_par is None
                          else np.ascontiguousarray(shape_par, float).reshape(n, 5))
        self.planes = np.ascontiguousarray(planes, float).reshape(-1, 6)
        self.period_x = float(period_x)
        self.x0 = float(x0)
        self.dem = dict(dem)  # E, poisson, mu, alpha, enabled, friction_speed
        self.gravity = np.asarray(gravity, float)
        self.area = np.asarray(area if area is not None else math.pi * self.radius_eq ** 2, float)
        self.shape_names = shape_names or []
        from hpc_sphdem.dem.contacts import empty_history

        self.hist_keys, self.hist_fs = empty_history()
        self._hist_start = (self.hist_keys, self.hist_fs)
        # the last evaluation's pieces, for diagnostics
        self.f_hydro = np.zeros((n, 2))
        self.t_hydro = np.zeros(n)
        self.s_hydro = np.zeros((n, 4))
        self.f_contact = np.zeros((n, 2))
        self.t_contact = np.zeros(n)
        self.s_contact = np.zeros((n, 4))
        self.plane_force = np.zeros((len(self.planes), 2))
        self.vmax_contact = 0.0

    # -- geometry helpers -------------------------------------------------------------------
    def set_outlines(self, shapes, shape_centre, dp):
        """Each grain's shape shrunk by one spacing dp (scaled about its centre by its inscribed
        radius, so an inset of >= dp everywhere for a convex shape): a fluid particle inside it
        has crossed the no-slip boundary. Not dp/2: the lattice staircase of a coarse grain's
        particles lets legitimate fluid particles sit a fraction of dp inside the true outline."""
        self.shape_centre = np.asarray(shape_centre, float).reshape(self.n, 2)
        self.shapes = list(shapes)
        # the outline along rays from the shape's centre: the fluid backstop's depth (kernels/
        # rows.py: grain_backstop_row)
        self.outline_r = np.array([radial_outline(sh) for sh in shapes]).reshape(self.n, -1)
        self.inner_shapes = []
        for sh in shapes:
            f = 1.0 - dp / max(sh.inscribed_radius(), 2.0 * dp)
            self.inner_shapes.append(sh.scaled(max(f, 0.05)))

    def surface_geometry(self, body, bx, by, dp):
        """(depth, nx, ny, curvature) of grain particles (their grain ids and body-frame
        offsets): how deep each lies under its grain's outline, the outline's outward normal
        there in the body frame and its signed curvature (geometry/surface.py); constant over
        the run."""
        from hpc_sphdem.geometry.surface import shape_depth

        depth = np.zeros(len(body))
        nx = np.zeros(len(body))
        ny = np.zeros(len(body))
        curv = np.zeros(len(body))
        for b in np.unique(body):
            rows = np.flatnonzero(body == b)
            q = np.stack([bx[rows], by[rows]], 1) - self.shape_centre[b]
            depth[rows], nx[rows], ny[rows], curv[rows] = shape_depth(self.shapes[b], q,
                                                                      dp / 8.0)
        return depth, nx, ny, curv

    def count_inside(self, x, y):
        """Number of points (x, y) (fluid particles) inside a grain's inset outline."""
        if not getattr(self, "inner_shapes", None) or len(x) == 0:
            return 0
        order = np.argsort(x, kind="stable")
        xs, ys = x[order], y[order]
        count = 0
        shifts = (0.0,) if self.period_x <= 0 else (-self.period_x, 0.0, self.period_x)
        for b in range(self.n):
            rb = self.bound_radius[b]
            for sx in shifts:
                cx = self.pos[b, 0] + sx
                lo, hi = np.searchsorted(xs, [cx - rb, cx + rb])
                if hi <= lo:
                    continue
                px = xs[lo:hi] - cx
                py = ys[lo:hi] - self.pos[b, 1]
                near = np.abs(py) <= rb
                if not near.any():
                    continue
                c, s = math.cos(self.angle[b]), math.sin(self.angle[b])
                bx = c * px[near] + s * py[near] - self.shape_centre[b, 0]
                by = -s * px[near] + c * py[near] - self.shape_centre[b, 1]
                count += int(np.count_nonzero(self.inner_shapes[b].contains(np.stack([bx, by], 1))))
        return count

    def branch(self, x, y, b):
        """Branch vectors from grain b's centroid to points (x, y), nearest periodic image."""
        rx = x - self.pos[b, 0]
        ry = y - self.pos[b, 1]
        if self.period_x > 0:
            rx -= self.period_x * np.round(rx / self.period_x)
        return rx, ry

    def particle_accelerations(self, kind, body, x, y, ax, ay):
        g = kind == GRAIN
        if not g.any():
            return
        b = body[g]
        rx, ry = self.branch(x[g], y[g], b)
        w = self.omega[b]
        al = self.alpha[b]
        ax[g] = self.acc[b, 0] - al * ry - w * w * rx
        ay[g] = self.acc[b, 1] + al * rx - w * w * ry

    def place_particles(self, solver):
        """Positions and velocities of the owned grain particles from the rigid-body state."""
        place = getattr(solver, "place_grain_particles", None)
        if place is not None:  # a device-resident solver updates its rows on the device
            place(self)
            return
        a = solver.p.a
        g = np.flatnonzero(a["kind"] == GRAIN)
        if len(g) == 0:
            return
        b = a["body"][g]
        c = np.cos(self.angle[b])
        s = np.sin(self.angle[b])
        bx = a["bx"][g]
        by = a["by"][g]
        rx = c * bx - s * by
        ry = s * bx + c * by
        xg = self.pos[b, 0] + rx
        if self.period_x > 0:
            # the image nearest the particle's current place, NOT wrapped: a particle stays on its
            # rank until the migration at the end of the step, and a rank's halo finds the
            # neighbours of an owned particle only where it is (a mid-step wrap across the
            # periodic seam would cut it off from them on a multi-rank run)
            xg -= self.period_x * np.round((xg - a["x"][g]) / self.period_x)
        a["x"][g] = xg
        a["y"][g] = self.pos[b, 1] + ry
        a["vx"][g] = self.vel[b, 0] - self.omega[b] * ry
        a["vy"][g] = self.vel[b, 1] + self.omega[b] * rx

    # -- forces -----------------------------------------------------------------------------
    def absorb(self, solver, rates, commit=False, dt_hist=0.0, contacts=True):
        """Sum the fluid forces on the grains (Allreduce), add DEM and gravity; set acc, alpha.

        contacts=False keeps the last contact forces: the sub-cycle of full_step computes its own.
        """
        n = self.n
        partial = getattr(solver, "grain_partial_sums", None)  # device-resident solver
        buf = partial(self) if partial is not None else self.partial_sums(solver)
        buf = solver.allreduce_sum(buf.ravel()).reshape(n, 7)
        self.f_hydro = buf[:, 0:2].copy()
        self.t_hydro = buf[:, 2].copy()
        self.s_hydro = buf[:, 3:7].copy()
        if contacts:
            self.contacts(dt_hist, commit)
            self.add_plane_force(solver, rates)
        self._set_accelerations()

    def add_plane_force(self, solver, rates):
        if solver.comm.Get_rank() == 0 and len(self.plane_force) and rates is not None:
            nw = min(len(self.plane_force), rates.wall_force.shape[0])
            rates.wall_force[:nw] += self.plane_force[:nw]

    def _set_accelerations(self):
        F = self.f_hydro + self.f_contact + self.mass[:, None] * self.gravity[None, :]
        T = self.t_hydro + self.t_contact
        free = self.motion == FREE
        self.acc[:] = 0.0
        self.alpha[:] = 0.0
        self.acc[free] = F[free] / self.mass[free, None]
        self.alpha[free] = T[free] / self.inertia[free]

    def partial_sums(self, solver):
        """This rank's force, torque and stresslet moments per grain (n x 7), in row order."""
        a = solver.p.a
        g = a["kind"] == GRAIN
        b = a["body"][g]
        fx = solver.solid_fx[g]
        fy = solver.solid_fy[g]
        rx, ry = self.branch(a["x"][g], a["y"][g], b)
        buf = np.zeros((self.n, 7))
        for col, val in enumerate((fx, fy, rx * fy - ry * fx, rx * fx, rx * fy, ry * fx, ry * fy)):
            buf[:, col] = np.bincount(b, weights=val, minlength=self.n)
        tq = getattr(solver, "solid_torque", None)
        if tq is not None:
            # the spin form hands each pair's orbital torque to the two particles' spins: a grain
            # particle's share is the grain's (together: each pair force acting at its midpoint)
            buf[:, 2] += np.bincount(b, weights=tq[g], minlength=self.n)
        mom = getattr(solver, "pair_moment", None)
        if mom is not None:
            # each fluid-grain pair force at the pair's midpoint (kernels.cpu.pair_moments)
            for c in range(4):
                buf[:, 3 + c] += np.bincount(b, weights=mom[g, c], minlength=self.n)
        backstop = getattr(solver, "grain_backstop_sums", None)
        if backstop is not None:  # the fluid backstop's reaction (kernels/host.py)
            buf += backstop
        return no_stresslet_unless_due(solver, buf)

    def contacts(self, dt_hist, commit):
        if not self.dem.get("enabled", True) or self.n == 0:
            return
        from hpc_sphdem.dem.contacts import dem_forces
        from hpc_sphdem.dem.law import DEFAULT_FRICTION_SPEED

        d = self.dem
        keys, fs = self._hist_start
        f, t, s, pf, k_out, fs_out = dem_forces(
            self.pos, self.angle, self.vel, self.omega, self.mass, self.radius_eq,
            self.bound_radius, self.mobile, self.sphere_offsets, self.sphere_start, self.r_s,
            self.planes, self.period_x, d["E"], d["poisson"], d["mu"], d["alpha"], dt_hist,
            keys, fs, self.shape_kind, self.shape_par,
            d.get("friction_speed", DEFAULT_FRICTION_SPEED))
        if d.get("repulsion_range", 0.0) > 0.0:
            from hpc_sphdem.dem.repulsion import add_repulsion

            # range in spacings (dp = 2 r_s); disks only (scenes/base.with_grains checks)
            add_repulsion(self.pos, self.radius_eq, self.mobile, self.planes, float(self.period_x),
                          d["repulsion_range"] * 2.0 * self.r_s, d["repulsion_force"], f, s, pf)
        self.f_contact, self.t_contact, self.s_contact, self.plane_force = f, t, s, pf
        if commit:
            self.hist_keys, self.hist_fs = k_out, fs_out

    def substeps_for(self, dt, dt_dem):
        """DEM sub-steps in a step dt: the configured N, or (auto) enough to keep each <= dt_dem."""
        n = self.dem.get("substeps", 1)
        if n != "auto":
            return int(n)
        if not math.isfinite(dt_dem) or dt <= dt_dem:
            return 1
        return min(MAX_AUTO_SUBSTEPS, int(math.ceil(dt / dt_dem * (1.0 - 1e-12))))

    def approach_speed(self):
        """A bound on the approach speed of two grains: twice the largest velocity component
        plus twice the largest rim speed."""
        return float(np.abs(self.vel).max()) * 2.0 + float(np.abs(self.omega * self.radius_eq).max()) * 2.0

    def dt_limit(self):
        """Third term of Eq. 16: resolve the Hertz contact time by >= 50 steps."""
        if not self.dem.get("enabled", True) or self.n == 0:
            return math.inf
        from hpc_sphdem.dem import cpu as dem

        E_star = dem.effective_modulus(self.dem["E"], self.dem["poisson"], self.dem["E"], self.dem["poisson"])
        m = float(self.mass[self.motion == FREE].min()) if (self.motion == FREE).any() else float(self.mass.min())
        r = float(self.radius_eq.min())
        # a scene that knows its approach speeds (shear: ~gamma_dot D) says so; else the grain speeds
        v = self.dem["v_ref"] if self.dem.get("v_ref") else max(self.approach_speed(), 1e-12)
        # the lightest grain pair (M* = M/2, R* = R/2) has the shortest contact
        return dem.dt_dem(0.5 * m, 0.5 * r, E_star, v)

    # -- the symplectic stages --------------------------------------------------------------
    def _prescribe(self):
        p = self.motion == PRESCRIBED
        self.vel[p] = self.prescribed_vel[p]
        self.omega[p] = self.prescribed_omega[p]

    def half_step(self, solver, hd):
        self._hist_start = (self.hist_keys, self.hist_fs)
        self._n_state = (self.pos.copy(), self.angle.copy(), self.vel.copy(), self.omega.copy())
        self._acc_n = (self.acc.copy(), self.alpha.copy())
        self.pos += hd * self.vel
        self.angle += hd * self.omega
        free = self.motion == FREE
        self.vel[free] += hd * self.acc[free]
        self.omega[free] += hd * self.alpha[free]
        self._prescribe()
        self._wrap()
        self.place_particles(solver)

    def full_step(self, solver, dt, n_sub=1, rates=None):
        if n_sub > 1:
            self._subcycle(dt, n_sub)
            self.add_plane_force(solver, rates)
            self.place_particles(solver)
            return
        pos_n, ang_n, vel_n, om_n = self._n_state
        free = self.motion == FREE
        self.vel[free] = vel_n[free] + dt * self.acc[free]
        self.omega[free] = om_n[free] + dt * self.alpha[free]
        self._prescribe()
        # x^{n+1} = x^{n+1/2} + dt/2 v^{n+1}
        self.pos += 0.5 * dt * self.vel
        self.angle += 0.5 * dt * self.omega
        self._wrap()
        self.place_particles(solver)

    def _subcycle(self, dt, n_sub):
        """Rigid bodies + DEM over one fluid step in n_sub position-Verlet sub-steps.

        The hydrodynamic force and torque of the fluid step's half-step evaluation are held
        constant (the fluid is not re-evaluated); the contacts and their tangential history are
        updated every sub-step. n_sub = 1 would be the single-step path exactly: the same
        predictor (v + dt/2 a) at the half step, the contact there, then the kick and drift.
        Contact forces, torques, stresslets and wall forces are averaged over the sub-steps (the
        impulse-weighted value the diagnostics of the fluid step need).
        """
        pos_n, ang_n, vel_n, om_n = self._n_state
        self.pos[:] = pos_n
        self.angle[:] = ang_n
        self.vel[:] = vel_n
        self.omega[:] = om_n
        self.hist_keys, self.hist_fs = self._hist_start
        ds = dt / n_sub
        hs = 0.5 * ds
        free = self.motion == FREE
        # the first predictor uses the start-of-step acceleration, as the half step did
        acc, alpha = self._acc_n
        sums = [np.zeros_like(self.f_contact), np.zeros_like(self.t_contact),
                np.zeros_like(self.s_contact), np.zeros_like(self.plane_force)]
        for _ in range(n_sub):
            vel_k, om_k = self.vel.copy(), self.omega.copy()
            self.pos += hs * self.vel
            self.angle += hs * self.omega
            self.vel[free] += hs * acc[free]
            self.omega[free] += hs * alpha[free]
            self._prescribe()
            self._wrap()
            self._hist_start = (self.hist_keys, self.hist_fs)
            self.contacts(ds, commit=True)
            for acc_sum, part in zip(sums, (self.f_contact, self.t_contact, self.s_contact,
                                            self.plane_force)):
                acc_sum += part
            self._set_accelerations()
            acc, alpha = self.acc.copy(), self.alpha.copy()
            self.vel[free] = vel_k[free] + ds * acc[free]
            self.omega[free] = om_k[free] + ds * alpha[free]
            self._prescribe()
            self.pos += hs * self.vel
            self.angle += hs * self.omega
            self._wrap()
        self.f_contact, self.t_contact, self.s_contact, self.plane_force = (v / n_sub for v in sums)
        self._hist_start = (self.hist_keys, self.hist_fs)

    def _wrap(self):
        if self.period_x > 0:
            self.pos[:, 0] = self.x0 + np.mod(self.pos[:, 0] - self.x0, self.period_x)

    # -- checkpoint -------------------------------------------------------------------------
    def state_arrays(self):
        return {"grain_pos": self.pos, "grain_angle": self.angle, "grain_vel": self.vel,
                "grain_omega": self.omega, "grain_acc": self.acc, "grain_alpha": self.alpha,
                "grain_hist_keys": self.hist_keys, "grain_hist_fs": self.hist_fs}

    def load_state_arrays(self, rep):
        self.pos[:] = rep["grain_pos"]
        self.angle[:] = rep["grain_angle"]
        self.vel[:] = rep["grain_vel"]
        self.omega[:] = rep["grain_omega"]
        self.acc[:] = rep["grain_acc"]
        self.alpha[:] = rep["grain_alpha"]
        self.hist_keys = np.ascontiguousarray(rep["grain_hist_keys"], np.int64).reshape(-1, 2)
        self.hist_fs = np.ascontiguousarray(rep["grain_hist_fs"], float).reshape(-1, 2)
        self._hist_start = (self.hist_keys, self.hist_fs)


def build_grains(shapes, centres, angles, dp, rho_s, lattice_origin, period_x, x0, planes, dem,
                 gravity, motion=None, velocities=None, omegas=None, rho0=1000.0):
    """Discretise grains on the fluid lattice; returns (GrainSet, particle block, lattice mask fn).

    shapes: one Shape per grain. The rigid body's centroid and inertia are those of its particles
    (so the realised solid fraction and the mass agree with what the fluid sees).
    """
    from hpc_sphdem.dem.contact_geometry import outline_of
    from hpc_sphdem.geometry.clumps import clump_spheres
    from hpc_sphdem.geometry.lattice import fill_shape

    n = len(shapes)
    motion = np.full(n, FREE, np.int8) if motion is None else np.asarray(motion, np.int8)
    xs, ys, bxs, bys, bodies = [], [], [], [], []
    pos = np.zeros((n, 2))
    mass = np.zeros(n)
    inertia = np.zeros(n)
    req = np.zeros(n)
    area = np.zeros(n)
    bound = np.zeros(n)
    offsets = []
    start = [0]
    r_s = 0.5 * dp
    shape_centre = np.zeros((n, 2))  # the shape's own centre in the body frame
    kinds = np.zeros(n, np.int8)
    pars = np.zeros((n, 5))
    cache = {}
    for i, (shape, c, th) in enumerate(zip(shapes, centres, angles)):
        pts = fill_shape(shape, dp, c, th, lattice_origin, period_x if period_x > 0 else None)
        if len(pts) == 0:
            raise ValueError(f"grain {i} has no particle at dp={dp:.4g}: refine the resolution")
        # particle centroid, with the periodic images unwrapped around the shape centre
        rx = pts[:, 0] - c[0]
        if period_x > 0:
            rx -= period_x * np.round(rx / period_x)
        ry = pts[:, 1] - c[1]
        cx, cy = rx.mean(), ry.mean()
        X = np.array([c[0] + cx, c[1] + cy])
        rxc, ryc = rx - cx, ry - cy
        m_k = rho_s * dp * dp
        mass[i] = m_k * len(pts)
        inertia[i] = m_k * np.sum(rxc ** 2 + ryc ** 2) + mass[i] * dp * dp / 6.0
        R = _rot(th)
        body = np.stack([rxc, ryc], 1) @ R  # world -> body: R^T v
        xs.append(pts[:, 0])
        ys.append(pts[:, 1])
        bxs.append(body[:, 0])
        bys.append(body[:, 1])
        bodies.append(np.full(len(pts), i, np.int32))
        pos[i] = X
        key = id(shape)
        if key not in cache:
            cache[key] = clump_spheres(shape, dp)[0]
        sph = cache[key] - np.array([cx, cy]) @ R  # shape-centroid frame -> particle-centroid frame
        offsets.append(sph)
        start.append(start[-1] + len(sph))
        shape_centre[i] = -np.array([cx, cy]) @ R
        kinds[i], pars[i] = outline_of(shape, shape_centre[i])
        # the broad phase must enclose both the clump and the outline
        bound[i] = max(np.sqrt((sph ** 2).sum(1)).max() + r_s,
                       shape.bounding_radius() + np.hypot(*shape_centre[i]))
        area[i] = len(pts) * dp * dp
        req[i] = shape.equivalent_radius()
    if period_x > 0:
        pos[:, 0] = x0 + np.mod(pos[:, 0] - x0, period_x)
    gs = GrainSet(pos, np.asarray(angles, float), mass, inertia, req, bound, motion,
                  np.concatenate(offsets) if offsets else np.zeros((0, 2)), np.array(start),
                  r_s, planes, period_x, x0, dem, gravity, velocities, omegas, area=area,
                  shape_kind=kinds, shape_par=pars)
    gs.set_outlines(shapes, shape_centre, dp)
    x = np.concatenate(xs) if xs else np.zeros(0)
    y = np.concatenate(ys) if ys else np.zeros(0)
    nn = len(x)
    bidx = np.concatenate(bodies) if bodies else np.zeros(0, np.int32)
    # initial particle velocities from the body motion
    rxw, ryw = gs.branch(x, y, bidx)
    block = {"x": x, "y": y,
             "vx": gs.vel[bidx, 0] - gs.omega[bidx] * ryw, "vy": gs.vel[bidx, 1] + gs.omega[bidx] * rxw,
             "rho": np.full(nn, rho0), "mass": np.zeros(nn), "vol": np.full(nn, dp * dp),
             "kind": np.full(nn, GRAIN, np.int8), "body": bidx,
             "bx": np.concatenate(bxs) if bxs else np.zeros(0),
             "by": np.concatenate(bys) if bys else np.zeros(0)}
    return gs, block


def remove_covered(fluid: dict, solid: dict, dp):
    """Drop fluid lattice points that coincide with grain particles (same lattice)."""
    if len(solid["x"]) == 0:
        return fluid
    key_f = np.round(fluid["x"] / dp * 2).astype(np.int64) * 10_000_019 + np.round(fluid["y"] / dp * 2).astype(np.int64)
    key_s = np.round(solid["x"] / dp * 2).astype(np.int64) * 10_000_019 + np.round(solid["y"] / dp * 2).astype(np.int64)
    keep = ~np.isin(key_f, key_s)
    return {k: v[keep] for k, v in fluid.items()}


def dem_params(cfg_dem):
    """DEM constants from the scene's `dem` section (Table I defaults) with the damping mapping."""
    from hpc_sphdem.dem.damping import alpha_from_restitution
    from hpc_sphdem.dem.law import DEFAULT_FRICTION_SPEED

    return {"E": cfg_dem["E"], "poisson": cfg_dem["poisson"], "mu": cfg_dem["mu"],
            "alpha": alpha_from_restitution(cfg_dem["e"]), "enabled": cfg_dem["enabled"],
            "v_ref": cfg_dem.get("v_ref", 0.0) or 0.0, "substeps": cfg_dem.get("substeps", 1),
            "friction_speed": cfg_dem.get("friction_speed", DEFAULT_FRICTION_SPEED),
            "repulsion_range": cfg_dem.get("repulsion_range", 0.0) or 0.0,
            "repulsion_force": cfg_dem.get("repulsion_force") or 0.0}
