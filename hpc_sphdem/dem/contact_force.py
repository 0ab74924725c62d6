"""The force of one DEM contact, written once for both backends.

:func:`contact_force` (and :func:`plane_height`, where the plane loops start) is a plain Python
function over scalars and the grain arrays; it calls the
contact law of :mod:`.law` by bare name. :mod:`.contacts` compiles it with ``njit`` against the
CPU builds of :mod:`.cpu`; :mod:`.cuda` compiles the same code object with
``cuda.jit(device=True)`` against the device builds (:func:`rebind`), so the contact geometry,
the relative velocity and the law's use are one text on the CPU and the GPU.
"""
import math
import types

from hpc_sphdem.dem.cpu import (effective_mass, effective_radius, hertz_normal_force,  # noqa: F401
                                normal_damping, normal_stiffness, project_history,
                                tangential_coefficients, tangential_force)

LAW = ("effective_mass", "effective_radius", "hertz_normal_force", "normal_damping",
       "normal_stiffness", "project_history", "tangential_coefficients", "tangential_force")


def contact_force(I, J, p_idx, delta, nx, ny, cx, cy, sx, pos, vel, omega, mass, radius_eq,
                  mobile, planes, E_star, mu, v_f, alpha, dt, has_prev, hsx, hsy):
    """Force on I of its contact with grain J >= 0 (image shifted by sx along x) or plane p_idx.

    delta the overlap, n = (nx, ny) the unit normal from J to I, (cx, cy) the contact point,
    (hsx, hsy) the stored world-frame spring (used when has_prev), v_f the friction
    speed of the cap (:func:`.law.tangential_force`). Returns (fx, fy, rIx, rIy,
    rJx, rJy, fs_x, fs_y): the force, the branch vectors of I and J (J's zero at a plane) and
    the new spring as a world-frame vector along the current tangent.
    """
    rIx = cx - pos[I, 0]
    rIy = cy - pos[I, 1]
    vx = vel[I, 0] - omega[I] * rIy
    vy = vel[I, 1] + omega[I] * rIx
    M_I = mass[I] if mobile[I] != 0 else math.inf
    if J >= 0:
        rJx = cx - (pos[J, 0] + sx)
        rJy = cy - pos[J, 1]
        vx -= vel[J, 0] - omega[J] * rJy
        vy -= vel[J, 1] + omega[J] * rJx
        M_J = mass[J] if mobile[J] != 0 else math.inf
        R_star = effective_radius(radius_eq[I], radius_eq[J])
    else:
        rJx = 0.0
        rJy = 0.0
        vx -= planes[p_idx, 4]
        vy -= planes[p_idx, 5]
        M_J = math.inf
        R_star = radius_eq[I]
    M_star = effective_mass(M_I, M_J)
    tx = -ny
    ty = nx
    v_n = vx * nx + vy * ny
    v_t = vx * tx + vy * ty
    k_n = normal_stiffness(E_star, R_star)
    c_n = normal_damping(alpha, M_star, k_n)
    f_n = hertz_normal_force(delta, v_n, k_n, c_n)
    fs_prev = 0.0
    if has_prev:
        fs_prev = project_history(hsx, hsy, tx, ty)
    k_t, c_t = tangential_coefficients(k_n, c_n, delta)
    f_t, fs_new = tangential_force(fs_prev, v_t, k_t, c_t, dt, mu, f_n, v_f)
    fx = f_n * nx + f_t * tx
    fy = f_n * ny + f_t * ty
    return fx, fy, rIx, rIy, rJx, rJy, fs_new * tx, fs_new * ty


def plane_height(planes, p, pos, I):
    """Plane p (``planes[p] = [px, py, nx, ny, vx, vy]``) seen from grain I: (px, py, nx, ny,
    height), its point and unit normal and the height of I's centroid above it along the normal
    (I cannot touch it where the height is at least its bound radius)."""
    px = planes[p, 0]
    py = planes[p, 1]
    nx = planes[p, 2]
    ny = planes[p, 3]
    return px, py, nx, ny, (pos[I, 0] - px) * nx + (pos[I, 1] - py) * ny


def rebind(fn, **law):
    """The same code with other builds of the law functions (the device ones) as its globals."""
    g = dict(fn.__globals__)
    g.update(law)
    return types.FunctionType(fn.__code__, g, fn.__name__, fn.__defaults__, fn.__closure__)
