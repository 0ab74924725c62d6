"""Contact geometry from the grains' own outlines, written once for both backends.

A grain's outline is ``shape_kind`` (a constant below) and ``shape_par`` (five floats: three for the
shape, then the body-frame offset (ox, oy) of the shape's centre from the grain's centroid ``pos``)
in its body frame (rotated by its angle). The offset places the outline where the scene put the
shape: the centroid is that of the grain's lattice particles (the rigid body's centre of mass),
which misses the shape's centre by a discretisation error (0.09 dp for R = 2.3 dp); a contact's
torque is taken about the centroid, so a disk's central force has an arm of that offset.

* ``DISK``      (R, -, -):   the circle of radius R,
* ``ELLIPSE``   (a, b, -):   semi-axis a along body x, b along body y,
* ``SUNFLOWER`` (r0, A, k):  the polar rose r(t) = r0 (1 + A cos(k t)),
* ``CLUMP``     (-, -, -):   no analytic outline: the contact uses the clump discs (polygons, and
  any grain given without a shape).

How a contact is found (normal n from J to I, overlap delta, contact point midway through it)
-----------------------------------------------------------------------------------------
* disk-disk: the centre line and delta = R_I + R_J - d, exactly;
* disk or ellipse pairs (:func:`convex_pair`): the minimum over the normal's angle phi of the
  support-function overlap g(phi) = h_J(n) + h_I(-n) - (x_I - x_J) . n, the penetration depth of
  two convex outlines; its minimiser is the common normal (g' = (p_J - p_I) . t = 0: the two
  support points lie on one normal line) and g there is the overlap along it. Found from the best
  of 24 directions by a bracketed Newton iteration (g'' = rho_I + rho_J - g, the radii of
  curvature at the support points), to round-off; a direction with g < 0 separates the two
  (no contact) and ends the search at once, the centre line being tried first;
* disk, ellipse or sunflower on a wall (:func:`convex_wall`, :func:`sunflower_support`): the
  outline's support point along minus the wall normal, exact (a sunflower's is on one of its
  petals facing the wall: Newton's method from each such petal tip);
* a sunflower against another grain (:func:`curve_pair`): a sunflower is not convex, so which
  petal touches what is first located by the closest clump disc pair (the clump is the better
  answer for that: it knows every petal and notch), then refined on the outlines by Newton's
  method on the two outline parameters for the common-normal conditions
  T_I x T_J = 0 (parallel tangents) and (p_I - p_J) . T_J = 0 (separation along the normal); a
  search that does not converge near its start keeps the clump disc answer;
* a clump (polygon) pair: the deepest clump disc pair (:func:`pair_contact`), as before. A
  polygon's corners have no normal, and the clump's discs round them by r_s.

Every function is a plain function on scalars in the subset that ``numba.njit`` and
``numba.cuda.jit(device=True)`` both accept. A function calls others only by bare name;
:func:`build` compiles them in the order of :data:`ORDER`, each with its callees' builds as its
globals (the rebinding of :mod:`.contact_force`), so the CPU and the device run one text.
"""
import math

from hpc_sphdem.dem.contact_force import rebind

CLUMP = 0
DISK = 1
ELLIPSE = 2
SUNFLOWER = 3


def is_convex_smooth(kind):
    """Disks and ellipses: the support-function contact (:func:`convex_pair`)."""
    return kind == DISK or kind == ELLIPSE


def support_point(kind, p0, p1, ux, uy):
    """Body-frame point of a disk or ellipse farthest along the unit body direction (ux, uy),
    and the outline's radius of curvature there: (x, y, rho).

    Ellipse: the support value is h = sqrt(a^2 ux^2 + b^2 uy^2), the point (a^2 ux, b^2 uy) / h
    and rho = a^2 b^2 / h^3."""
    if kind == DISK:
        return p0 * ux, p0 * uy, p0
    a2 = p0 * p0
    b2 = p1 * p1
    h = math.sqrt(a2 * ux * ux + b2 * uy * uy)
    return a2 * ux / h, b2 * uy / h, a2 * b2 / (h * h * h)


def outline_point(kind, p0, p1, p2, t):
    """Body-frame point of a smooth outline at its parameter t, with its first and second
    derivatives (counter-clockwise): (x, y, dx, dy, ddx, ddy). Disk and sunflower: t is the
    polar angle; ellipse: (a cos t, b sin t)."""
    c = math.cos(t)
    s = math.sin(t)
    if kind == ELLIPSE:
        return p0 * c, p1 * s, -p0 * s, p1 * c, -p0 * c, -p1 * s
    if kind == DISK:
        r = p0
        r1 = 0.0
        r2 = 0.0
    else:
        ck = math.cos(p2 * t)
        sk = math.sin(p2 * t)
        r = p0 * (1.0 + p1 * ck)
        r1 = -p0 * p1 * p2 * sk
        r2 = -p0 * p1 * p2 * p2 * ck
    return (r * c, r * s, r1 * c - r * s, r1 * s + r * c,
            r2 * c - 2.0 * r1 * s - r * c, r2 * s + 2.0 * r1 * c - r * s)


def outline_parameter(kind, p0, p1, x, y):
    """The outline parameter of the point of the outline nearest in angle to the body point
    (x, y): where a clump disc sits, the start of the Newton search on the outline."""
    if kind == ELLIPSE:
        return math.atan2(y / p1, x / p0)
    return math.atan2(y, x)


def pair_contact(xa, ya, xb, yb, sx, ddx, ddy, d2min, r_s):
    """Overlap, normal and contact point of the deepest disc pair: disc a of I at (xa, ya), disc
    b of J at (xb, yb) (J's image shifted by sx), d2min their squared distance, (ddx, ddy) the
    centroid separation (the normal when the discs coincide). Returns (delta, nx, ny, cx, cy)."""
    d = math.sqrt(d2min)
    delta = 2.0 * r_s - d
    if d > 1e-12 * r_s:
        nx = (xa - xb - sx) / d
        ny = (ya - yb) / d
    else:
        dd = math.sqrt(ddx * ddx + ddy * ddy)
        if dd > 0.0:
            nx = ddx / dd
            ny = ddy / dd
        else:
            nx = 1.0
            ny = 0.0
    cx = xb + sx + (r_s - 0.5 * delta) * nx
    cy = yb + (r_s - 0.5 * delta) * ny
    return delta, nx, ny, cx, cy


# -- composites (call the functions above by bare name) ----------------------------------------
#: directions sampled before the Newton search of :func:`convex_pair`
N_DIRECTIONS = 24


def support_gap(kI, aI, bI, xI, yI, cI, sI, kJ, aJ, bJ, xJ, yJ, cJ, sJ, phi):
    """g(phi), g'(phi), g''(phi) of :func:`convex_pair` and the two support points (world):
    (g, g1, g2, pIx, pIy, pJx, pJy); (c, s) the cosine and sine of each grain's angle."""
    nx = math.cos(phi)
    ny = math.sin(phi)
    qx, qy, rho_J = support_point(kJ, aJ, bJ, cJ * nx + sJ * ny, -sJ * nx + cJ * ny)
    pJx = xJ + cJ * qx - sJ * qy
    pJy = yJ + sJ * qx + cJ * qy
    qx, qy, rho_I = support_point(kI, aI, bI, -(cI * nx + sI * ny), sI * nx - cI * ny)
    pIx = xI + cI * qx - sI * qy
    pIy = yI + sI * qx + cI * qy
    ex = pJx - pIx
    ey = pJy - pIy
    g = ex * nx + ey * ny
    return g, ey * nx - ex * ny, rho_I + rho_J - g, pIx, pIy, pJx, pJy


def outline_world(kind, p0, p1, p2, x, y, c, s, t):
    """World point and derivatives of grain outline at parameter t (grain at (x, y), angle with
    cosine c and sine s): (px, py, tx, ty, dx, dy), t = dp/dt and d = d2p/dt2."""
    bx, by, b1x, b1y, b2x, b2y = outline_point(kind, p0, p1, p2, t)
    return (x + c * bx - s * by, y + s * bx + c * by, c * b1x - s * b1y, s * b1x + c * b1y,
            c * b2x - s * b2y, s * b2x + c * b2y)


def convex_pair(kI, aI, bI, xI, yI, thI, kJ, aJ, bJ, xJ, yJ, thJ):
    """Disk or ellipse I at (xI, yI) against disk or ellipse J at (xJ, yJ) (J's image):
    (delta, nx, ny, cx, cy), delta <= 0 when apart. See the module docstring."""
    dx = xI - xJ
    dy = yI - yJ
    if kI == DISK and kJ == DISK:
        d = math.sqrt(dx * dx + dy * dy)
        nx = 1.0
        ny = 0.0
        if d > 0.0:
            nx = dx / d
            ny = dy / d
        delta = aI + aJ - d
        return delta, nx, ny, xJ + (aJ - 0.5 * delta) * nx, yJ + (aJ - 0.5 * delta) * ny
    cI = math.cos(thI)
    sI = math.sin(thI)
    cJ = math.cos(thJ)
    sJ = math.sin(thJ)
    step = 2.0 * math.pi / N_DIRECTIONS
    phi0 = math.atan2(dy, dx)
    best = phi0
    g_best = math.inf
    for k in range(N_DIRECTIONS):
        phi = phi0 + k * step
        g, g1, g2, pIx, pIy, pJx, pJy = support_gap(kI, aI, bI, xI, yI, cI, sI,
                                                    kJ, aJ, bJ, xJ, yJ, cJ, sJ, phi)
        if g < 0.0:  # a separating direction (the centre line first): no contact
            return g, math.cos(phi), math.sin(phi), 0.5 * (pIx + pJx), 0.5 * (pIy + pJy)
        if g < g_best:
            g_best = g
            best = phi
    # the minimum lies within one sample of the best one: bracketed Newton on g' = 0
    lo = best - step
    hi = best + step
    phi = best
    g = g_best
    g1 = 0.0
    pIx = pIy = pJx = pJy = 0.0
    for it in range(64):
        g, g1, g2, pIx, pIy, pJx, pJy = support_gap(kI, aI, bI, xI, yI, cI, sI,
                                                    kJ, aJ, bJ, xJ, yJ, cJ, sJ, phi)
        if g1 > 0.0:
            hi = phi
        else:
            lo = phi
        nxt = 0.5 * (lo + hi)
        if g2 > 0.0:
            newton = phi - g1 / g2
            if lo < newton and newton < hi:
                nxt = newton
        if abs(nxt - phi) <= 1e-15 * (1.0 + abs(phi)):
            break
        phi = nxt
    return g, math.cos(phi), math.sin(phi), 0.5 * (pIx + pJx), 0.5 * (pIy + pJy)


def convex_wall(kind, p0, p1, x, y, th, px, py, nx, ny):
    """Disk or ellipse at (x, y) against the plane through (px, py) with unit normal n into the
    domain: (delta, cx, cy), the depth of the outline's deepest point and the contact point."""
    c = math.cos(th)
    s = math.sin(th)
    qx, qy, rho = support_point(kind, p0, p1, -(c * nx + s * ny), s * nx - c * ny)
    dx = x + c * qx - s * qy
    dy = y + s * qx + c * qy
    delta = -((dx - px) * nx + (dy - py) * ny)
    return delta, dx + 0.5 * delta * nx, dy + 0.5 * delta * ny


#: largest Newton step on an outline parameter (rad): keeps the search on the seed's petal
MAX_STEP = 0.1
#: how far (rad) a refined contact may move from its clump seed and still be accepted
MAX_DRIFT = 0.5


def curve_pair(kI, aI, bI, gI, xI, yI, thI, kJ, aJ, bJ, gJ, xJ, yJ, thJ, s0, t0):
    """Common normal of two smooth outlines near their parameters (s0, t0): (ok, delta, nx, ny,
    cx, cy); ok is False when Newton's method does not converge near the start or the outward
    normals there do not face each other."""
    cI = math.cos(thI)
    sI = math.sin(thI)
    cJ = math.cos(thJ)
    sJ = math.sin(thJ)
    s = s0
    t = t0
    conv = False
    for it in range(40):
        pIx, pIy, tIx, tIy, dIx, dIy = outline_world(kI, aI, bI, gI, xI, yI, cI, sI, s)
        pJx, pJy, tJx, tJy, dJx, dJy = outline_world(kJ, aJ, bJ, gJ, xJ, yJ, cJ, sJ, t)
        ex = pIx - pJx
        ey = pIy - pJy
        f1 = tIx * tJy - tIy * tJx
        f2 = ex * tJx + ey * tJy
        a11 = dIx * tJy - dIy * tJx
        a12 = tIx * dJy - tIy * dJx
        a21 = tIx * tJx + tIy * tJy
        a22 = ex * dJx + ey * dJy - (tJx * tJx + tJy * tJy)
        det = a11 * a22 - a12 * a21
        if det == 0.0:
            break
        ds = (a12 * f2 - a22 * f1) / det
        dt = (a21 * f1 - a11 * f2) / det
        big = max(abs(ds), abs(dt))
        if big > MAX_STEP:
            ds *= MAX_STEP / big
            dt *= MAX_STEP / big
        s += ds
        t += dt
        if big < 1e-13:
            conv = True
            break
    pIx, pIy, tIx, tIy, dIx, dIy = outline_world(kI, aI, bI, gI, xI, yI, cI, sI, s)
    pJx, pJy, tJx, tJy, dJx, dJy = outline_world(kJ, aJ, bJ, gJ, xJ, yJ, cJ, sJ, t)
    lJ = math.sqrt(tJx * tJx + tJy * tJy)
    nx = tJy / lJ
    ny = -tJx / lJ
    facing = tIy * nx - tIx * ny < 0.0
    ok = conv and facing and abs(s - s0) < MAX_DRIFT and abs(t - t0) < MAX_DRIFT
    delta = (pJx - pIx) * nx + (pJy - pIy) * ny
    return ok, delta, nx, ny, 0.5 * (pIx + pJx), 0.5 * (pIy + pJy)


def sunflower_support(p0, p1, p2, x, y, th, ux, uy):
    """The point of a sunflower (r0, A, k) at (x, y), angle th, farthest along the unit world
    direction u: its convex hull's support point, on one of the petals facing u. Newton's
    method on d(p . u)/dt = 0 from each such petal's tip, kept within that petal: (px, py)."""
    c = math.cos(th)
    s = math.sin(th)
    k = int(p2 + 0.5)
    half = math.pi / k
    best = -math.inf
    bx = x
    by = y
    for j in range(k):
        t = 2.0 * half * j
        if math.cos(t + th) * ux + math.sin(t + th) * uy <= 0.0:
            continue  # a petal facing away from u
        t0 = t
        for it in range(30):
            qx, qy, tx, ty, dx, dy = outline_world(SUNFLOWER, p0, p1, p2, x, y, c, s, t)
            d2 = dx * ux + dy * uy
            if d2 >= 0.0:
                break
            step = -(tx * ux + ty * uy) / d2
            if abs(step) > 0.5 * half:
                step = math.copysign(0.5 * half, step)
            t += step
            if t > t0 + half:
                t = t0 + half
            if t < t0 - half:
                t = t0 - half
            if abs(step) < 1e-14:
                break
        qx, qy, tx, ty, dx, dy = outline_world(SUNFLOWER, p0, p1, p2, x, y, c, s, t)
        h = qx * ux + qy * uy
        if h > best:
            best = h
            bx = qx
            by = qy
    return bx, by


def pair_geometry(kI, aI, bI, gI, oxI, oyI, xI, yI, thI, kJ, aJ, bJ, gJ, oxJ, oyJ, xJ, yJ, thJ,
                  has_seed, xa, ya, xb, yb, sx, d2min, r_s):
    """The contact of grain I at (xI, yI) with grain J's image at (xJ, yJ) (J's own position
    shifted by sx along x), their outlines' centres offset by (ox, oy) in their body frames:
    (found, delta, nx, ny, cx, cy). (xa, ya), (xb, yb) (b unshifted) and
    d2min: the closest clump disc pair (closer than :func:`seed_reach`), when has_seed (needed
    unless both grains are disks or ellipses, see :func:`needs_discs`)."""
    cI = math.cos(thI)
    sI = math.sin(thI)
    cJ = math.cos(thJ)
    sJ = math.sin(thJ)
    xI = xI + cI * oxI - sI * oyI
    yI = yI + sI * oxI + cI * oyI
    xJ = xJ + cJ * oxJ - sJ * oyJ
    yJ = yJ + sJ * oxJ + cJ * oyJ
    if is_convex_smooth(kI) and is_convex_smooth(kJ):
        delta, nx, ny, cx, cy = convex_pair(kI, aI, bI, xI, yI, thI, kJ, aJ, bJ, xJ, yJ, thJ)
        return delta > 0.0, delta, nx, ny, cx, cy
    if not has_seed:
        return False, 0.0, 1.0, 0.0, 0.0, 0.0
    if kI != CLUMP and kJ != CLUMP:
        s0 = outline_parameter(kI, aI, bI, cI * (xa - xI) + sI * (ya - yI),
                               -sI * (xa - xI) + cI * (ya - yI))
        t0 = outline_parameter(kJ, aJ, bJ, cJ * (xb + sx - xJ) + sJ * (yb - yJ),
                               -sJ * (xb + sx - xJ) + cJ * (yb - yJ))
        ok, delta, nx, ny, cx, cy = curve_pair(kI, aI, bI, gI, xI, yI, thI,
                                               kJ, aJ, bJ, gJ, xJ, yJ, thJ, s0, t0)
        if ok:
            return delta > 0.0, delta, nx, ny, cx, cy
    if d2min >= 4.0 * r_s * r_s:  # a seed short of touching: no clump contact
        return False, 0.0, 1.0, 0.0, 0.0, 0.0
    delta, nx, ny, cx, cy = pair_contact(xa, ya, xb, yb, sx, xI - xJ, yI - yJ, d2min, r_s)
    return True, delta, nx, ny, cx, cy


def wall_geometry(kind, p0, p1, p2, ox, oy, x, y, th, px, py, nx, ny, has_seed, xs, ys, best,
                  r_s):
    """The contact of a grain at (x, y), its outline's centre offset by (ox, oy) in its body
    frame, with the plane through (px, py), unit normal n into the domain: (found, delta, cx,
    cy), from the outline's deepest point (disk, ellipse, sunflower: exact), else from (xs, ys),
    the clump's deepest disc, and best, its overlap r_s - distance, when has_seed."""
    c = math.cos(th)
    s = math.sin(th)
    x = x + c * ox - s * oy
    y = y + s * ox + c * oy
    if is_convex_smooth(kind):
        delta, cx, cy = convex_wall(kind, p0, p1, x, y, th, px, py, nx, ny)
        return delta > 0.0, delta, cx, cy
    if kind == SUNFLOWER:
        qx, qy = sunflower_support(p0, p1, p2, x, y, th, -nx, -ny)
        delta = -((qx - px) * nx + (qy - py) * ny)
        return delta > 0.0, delta, qx + 0.5 * delta * nx, qy + 0.5 * delta * ny
    if not has_seed or best <= 0.0:
        return False, 0.0, 0.0, 0.0
    return True, best, xs - (r_s - 0.5 * best) * nx, ys - (r_s - 0.5 * best) * ny


def needs_discs(kI, kJ):
    """Whether a pair's contact needs the clump disc search (its seed, or its whole answer)."""
    return not (is_convex_smooth(kI) and is_convex_smooth(kJ))


def wall_needs_discs(kind):
    """Whether a wall contact needs the clump discs: only a clump's (polygons)."""
    return kind == CLUMP


def seed_reach(kI, kJ, r_s):
    """Disc pairs closer than this seed a contact: 2 r_s (overlapping discs) where the clump is
    the answer; 3 r_s where a sunflower's outline refines it, because the clump's envelope lies
    inside the outline (by up to ~r_s at petal tips sharper than the discs) and the outlines
    can touch before the discs do."""
    if kI == CLUMP or kJ == CLUMP:
        return 2.0 * r_s
    return 3.0 * r_s


#: the functions in dependency order: each calls only functions before it
ORDER = ("is_convex_smooth", "support_point", "outline_point", "outline_parameter",
         "pair_contact", "support_gap", "outline_world", "convex_pair", "convex_wall",
         "curve_pair", "sunflower_support", "needs_discs", "wall_needs_discs", "seed_reach",
         "pair_geometry", "wall_geometry")


#: what the contact loops of both backends call
LOOP_CALLS = ("pair_geometry", "wall_geometry", "needs_discs", "seed_reach", "wall_needs_discs")


def build(compile_fn):
    """Every function of :data:`ORDER` compiled by ``compile_fn`` (``njit`` or a device jit),
    each calling the builds of the others: {name: build}."""
    built = {}
    for name in ORDER:
        built[name] = compile_fn(rebind(globals()[name], **built))
    return built


def loop_calls(compile_fn):
    """The builds of :data:`LOOP_CALLS` by ``compile_fn``, in that order."""
    built = build(compile_fn)
    return tuple(built[name] for name in LOOP_CALLS)


def outline_of(shape, offset=(0.0, 0.0)):
    """(shape_kind, shape_par) of a :mod:`hpc_sphdem.geometry.shapes` shape whose centre sits at
    ``offset`` from the grain's centroid (body frame); polygons (and any other shape) are
    ``CLUMP``: their contacts use the clump discs."""
    kind = getattr(shape, "kind", "")
    ox, oy = float(offset[0]), float(offset[1])
    if kind == "disk":
        return DISK, (shape.R, 0.0, 0.0, ox, oy)
    if kind == "ellipse":
        return ELLIPSE, (shape.a, shape.b, 0.0, ox, oy)
    if kind == "sunflower":
        return SUNFLOWER, (shape.r0, shape.amplitude, float(shape.petals), ox, oy)
    return CLUMP, (0.0, 0.0, 0.0, ox, oy)
