"""Numba kernels for hard-grain packing: exact pair overlap + RSA + MC relaxation.

Grain g of type k at scale s (0 < s <= 1) is the polygon

    W_g = centre_g + R(θ_g) (s V_k + d_g M_k),   d_g = s sag_k (1 + 5%) + gap/2

where V_k are the body-frame vertices of the curvature-adapted outline
polygon, M_k the miter vectors (moving the vertices by d M shifts every edge
outward by exactly d) and sag_k the largest chord sagitta of V_k, so W_g
*contains* the true grain inflated by gap/2.  Two grains are in conflict when
their W polygons intersect (edge crossing or containment); the broad phase
uses bounding circles, a quick accept uses the inscribed circles.  Disks
(``disk_mode``) are tested analytically.

All state lives in flat numpy arrays; the driver is ``packing.pack``.
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit

SAG_SAFETY = 1.05

# --------------------------------------------------------------------------
# primitives
# --------------------------------------------------------------------------


@njit(cache=True)
def _seg_cross(ax, ay, bx, by, cx, cy, dx, dy):
    """Closed-segment intersection (touching counts)."""
    d1 = (dx - cx) * (ay - cy) - (dy - cy) * (ax - cx)
    d2 = (dx - cx) * (by - cy) - (dy - cy) * (bx - cx)
    d3 = (bx - ax) * (cy - ay) - (by - ay) * (cx - ax)
    d4 = (bx - ax) * (dy - ay) - (by - ay) * (dx - ax)
    if ((d1 > 0.0 and d2 < 0.0) or (d1 < 0.0 and d2 > 0.0)) and (
            (d3 > 0.0 and d4 < 0.0) or (d3 < 0.0 and d4 > 0.0)):
        return True
    if d1 == 0.0 and min(cx, dx) <= ax <= max(cx, dx) and min(cy, dy) <= ay <= max(cy, dy):
        return True
    if d2 == 0.0 and min(cx, dx) <= bx <= max(cx, dx) and min(cy, dy) <= by <= max(cy, dy):
        return True
    if d3 == 0.0 and min(ax, bx) <= cx <= max(ax, bx) and min(ay, by) <= cy <= max(ay, by):
        return True
    if d4 == 0.0 and min(ax, bx) <= dx <= max(ax, bx) and min(ay, by) <= dy <= max(ay, by):
        return True
    return False


@njit(cache=True)
def _point_in_poly(px, py, W, n, sx):
    """Crossing-number test of (px, py) in polygon W[:n] shifted by sx in x."""
    inside = False
    j = n - 1
    for i in range(n):
        xi = W[i, 0] + sx
        yi = W[i, 1]
        xj = W[j, 0] + sx
        yj = W[j, 1]
        if (yi > py) != (yj > py):
            xint = xi + (py - yi) * (xj - xi) / (yj - yi)
            if px < xint:
                inside = not inside
        j = i
    return inside


@njit(cache=True)
def poly_overlap(Wa, na, cax, cay, Wb, nb, cbx, cby, sx, rba, rbb, ema, emb, ka, kb):
    """True if polygon A and polygon B (shifted by sx in x) intersect.

    ``c*`` are the centres (B's already shifted), ``rb*`` bounding radii,
    ``em*`` longest edge lengths, ``ka``/``kb`` int scratch arrays.
    """
    # edges of A that can reach B's bounding circle, and vice versa
    lim = (rbb + ema) * (rbb + ema)
    na_k = 0
    for i in range(na):
        i1 = i + 1 if i + 1 < na else 0
        d0 = (Wa[i, 0] - cbx) ** 2 + (Wa[i, 1] - cby) ** 2
        d1 = (Wa[i1, 0] - cbx) ** 2 + (Wa[i1, 1] - cby) ** 2
        if d0 <= lim or d1 <= lim:
            ka[na_k] = i
            na_k += 1
    lim = (rba + emb) * (rba + emb)
    nb_k = 0
    for i in range(nb):
        i1 = i + 1 if i + 1 < nb else 0
        d0 = (Wb[i, 0] + sx - cax) ** 2 + (Wb[i, 1] - cay) ** 2
        d1 = (Wb[i1, 0] + sx - cax) ** 2 + (Wb[i1, 1] - cay) ** 2
        if d0 <= lim or d1 <= lim:
            kb[nb_k] = i
            nb_k += 1
    for p in range(na_k):
        i = ka[p]
        i1 = i + 1 if i + 1 < na else 0
        ax = Wa[i, 0]
        ay = Wa[i, 1]
        bx = Wa[i1, 0]
        by = Wa[i1, 1]
        xlo = min(ax, bx)
        xhi = max(ax, bx)
        ylo = min(ay, by)
        yhi = max(ay, by)
        for q in range(nb_k):
            j = kb[q]
            j1 = j + 1 if j + 1 < nb else 0
            cx = Wb[j, 0] + sx
            cy = Wb[j, 1]
            dx = Wb[j1, 0] + sx
            dy = Wb[j1, 1]
            if max(cx, dx) < xlo or min(cx, dx) > xhi or max(cy, dy) < ylo or min(cy, dy) > yhi:
                continue
            if _seg_cross(ax, ay, bx, by, cx, cy, dx, dy):
                return True
    # no boundary crossing: overlap only if one contains the other
    if _point_in_poly(Wa[0, 0], Wa[0, 1], Wb, nb, sx):
        return True
    if _point_in_poly(Wb[0, 0] + sx, Wb[0, 1], Wa, na, 0.0):
        return True
    return False


def place_polygon(out, V, M, n, x, y, th, s, d):
    """out[:n] = (x, y) + R(th) (s V + d M)  (numpy, for callers outside the kernels)."""
    c, sn = math.cos(th), math.sin(th)
    b = s * V[:n] + d * M[:n]
    out[:n, 0] = x + c * b[:, 0] - sn * b[:, 1]
    out[:n, 1] = y + sn * b[:, 0] + c * b[:, 1]


# --------------------------------------------------------------------------
# packing state
# --------------------------------------------------------------------------
# geometry table per shape type k (float64 array G[k, :]):
G_RB, G_RIN, G_SAG, G_EMAX, G_MMAX = 0, 1, 2, 3, 4
# box params (float64 array B):
B_X0, B_X1, B_Y0, B_Y1, B_WALL, B_GAP, B_CELL = 0, 1, 2, 3, 4, 5, 6


@njit(cache=True)
def polygon_offset(G, k, s, gap):
    """Outward offset d of grain type k at scale s (see module docstring)."""
    return s * G[k, G_SAG] * SAG_SAFETY + 0.5 * gap + 1e-12 * G[k, G_RB]


@njit(cache=True)
def reach(G, k, s, gap, disk_mode):
    """(rb, d) of grain type k at scale s: the radius of the bounding circle of its W (a disk's
    own radius plus gap/2) and its polygon's outward offset d (0 for a disk)."""
    if disk_mode:
        return s * G[k, G_RB] + 0.5 * gap, 0.0
    d = polygon_offset(G, k, s, gap)
    return s * G[k, G_RB] + d * G[k, G_MMAX], d


@njit(cache=True)
def _conflicts(g, x, y, s, k, Wc, X, Y, S, T, W, NV, G, B, periodic, disk_mode,
               head, nxt, ncx, ncy, ka, kb):
    """Does grain g, tentatively at (x, y, scale s) with polygon Wc, conflict
    with any grain in the cell lists other than g itself?"""
    gap = B[B_GAP]
    Lx = B[B_X1] - B[B_X0]
    cx = min(max(int((x - B[B_X0]) / B[B_CELL]), 0), ncx - 1)
    cy = min(max(int((y - B[B_Y0]) / B[B_CELL]), 0), ncy - 1)
    rbg, dg = reach(G, k, s, gap, disk_mode)
    ring = G[k, G_RIN] * s
    emg = G[k, G_EMAX] * s + 2.0 * dg * G[k, G_MMAX]
    ng = NV[k]
    for ddx in range(-1, 2):
        ix = cx + ddx
        if periodic:
            ix = ix % ncx
        elif ix < 0 or ix >= ncx:
            continue
        for ddy in range(-1, 2):
            iy = cy + ddy
            if iy < 0 or iy >= ncy:
                continue
            j = head[ix * ncy + iy]
            while j >= 0:
                if j != g:
                    kj = T[j]
                    sj = S[j]
                    rbj, dj = reach(G, kj, sj, gap, disk_mode)
                    lim = rbg + rbj
                    for img in range(-1, 2):
                        if img != 0 and not periodic:
                            continue
                        sx = img * Lx
                        ex = X[j] + sx - x
                        ey = Y[j] - y
                        d2 = ex * ex + ey * ey
                        if d2 >= lim * lim:
                            continue
                        if disk_mode:
                            return True
                        qin = ring + sj * G[kj, G_RIN] + gap
                        if d2 < qin * qin:
                            return True
                        emj = G[kj, G_EMAX] * sj + 2.0 * dj * G[kj, G_MMAX]
                        if poly_overlap(Wc, ng, x, y, W[j], NV[kj], X[j] + sx, Y[j], sx,
                                        rbg, rbj, emg, emj, ka, kb):
                            return True
                j = nxt[j]
    return False


@njit(cache=True)
def _try(g, x, y, th, s, k, Wc, X, Y, S, T, W, V, M, NV, G, B, periodic, disk_mode,
         head, nxt, ncx, ncy, ka, kb):
    """Build grain g's polygon at (x, y, th, s) in Wc; True if it fits (walls
    and every other grain)."""
    wall = B[B_WALL]
    gap = B[B_GAP]
    if disk_mode:
        r = s * G[k, G_RB]
        if y - r < B[B_Y0] + wall or y + r > B[B_Y1] - wall:
            return False
        if not periodic and (x - r < B[B_X0] + wall or x + r > B[B_X1] - wall):
            return False
    else:
        n = NV[k]
        d = polygon_offset(G, k, s, gap)
        c = math.cos(th)
        sn = math.sin(th)
        ylo = 1e300
        yhi = -1e300
        xlo = 1e300
        xhi = -1e300
        for i in range(n):
            bx = s * V[k, i, 0] + d * M[k, i, 0]
            by = s * V[k, i, 1] + d * M[k, i, 1]
            px = x + c * bx - sn * by
            py = y + sn * bx + c * by
            Wc[i, 0] = px
            Wc[i, 1] = py
            ylo = min(ylo, py)
            yhi = max(yhi, py)
            xlo = min(xlo, px)
            xhi = max(xhi, px)
        h = 0.5 * gap  # W is inflated by >= gap/2 everywhere
        if ylo + h < B[B_Y0] + wall or yhi - h > B[B_Y1] - wall:
            return False
        if not periodic and (xlo + h < B[B_X0] + wall or xhi - h > B[B_X1] - wall):
            return False
    return not _conflicts(g, x, y, s, k, Wc, X, Y, S, T, W, NV, G, B, periodic, disk_mode,
                          head, nxt, ncx, ncy, ka, kb)


@njit(cache=True)
def kernel(mode, order, start, scale, rnd, stall, step, rot, grow,
           X, Y, S, T, TH, W, placed, V, M, NV, G, B, periodic, disk_mode,
           head, nxt, ncx, ncy):
    """All packing loops in one compiled function (one compilation).

    mode 0 -- random sequential addition: place grains order[start:], in
        turn, at scale ``scale`` with the random triples ``rnd`` (R,3) in
        [0,1); stop after ``stall`` consecutive rejections.
        Returns (next index in order, triples used, stalled).
    mode 1 -- hard-grain Monte Carlo: ``rnd`` holds n_sweeps*N triples; in
        each sweep every grain tries a displacement uniform in ±step and a
        rotation in ±rot[type], then (if shrunken) a growth by (1 + grow),
        else (1 + grow/8).  Needs cell size >= interaction range + 2 step.
        Returns (accepted moves, attempted moves, 0).
        Grains grow at most to ``scale`` (the cap).
    mode 2 -- count grains in conflict.  Returns (count, 0, 0).
    mode 3 -- rebuild every placed grain's polygon at its current scale.
    """
    N = X.shape[0]
    Lx = B[B_X1] - B[B_X0]
    ka = np.empty(W.shape[1], np.int64)
    kb = np.empty(W.shape[1], np.int64)
    Wc = np.empty((W.shape[1], 2))
    if mode == 0:
        nxt_i = start
        fails = 0
        used = 0
        for a in range(rnd.shape[0]):
            if nxt_i >= order.shape[0]:
                break
            used = a + 1
            g = order[nxt_i]
            k = T[g]
            rin = G[k, G_RIN] * scale
            lo_y = B[B_Y0] + B[B_WALL] + rin
            hi_y = B[B_Y1] - B[B_WALL] - rin
            if periodic:
                x = B[B_X0] + rnd[a, 0] * Lx
            else:
                x = B[B_X0] + B[B_WALL] + rin + rnd[a, 0] * max(Lx - 2 * (B[B_WALL] + rin), 0.0)
            y = lo_y + rnd[a, 1] * max(hi_y - lo_y, 0.0)
            th = 2.0 * math.pi * rnd[a, 2]
            if _try(g, x, y, th, scale, k, Wc, X, Y, S, T, W, V, M, NV, G, B, periodic,
                    disk_mode, head, nxt, ncx, ncy, ka, kb):
                X[g] = x
                Y[g] = y
                TH[g] = th
                S[g] = scale
                for i in range(NV[k]):
                    W[g, i, 0] = Wc[i, 0]
                    W[g, i, 1] = Wc[i, 1]
                placed[g] = True
                cx = min(max(int((x - B[B_X0]) / B[B_CELL]), 0), ncx - 1)
                cy = min(max(int((y - B[B_Y0]) / B[B_CELL]), 0), ncy - 1)
                nxt[g] = head[cx * ncy + cy]
                head[cx * ncy + cy] = g
                nxt_i += 1
                fails = 0
            else:
                fails += 1
                if fails >= stall:
                    return nxt_i, used, 1
        return nxt_i, used, 0

    if mode == 3:
        for g in range(N):
            if placed[g] and not disk_mode:
                k = T[g]
                d = polygon_offset(G, k, S[g], B[B_GAP])
                c = math.cos(TH[g])
                sn = math.sin(TH[g])
                for i in range(NV[k]):
                    bx = S[g] * V[k, i, 0] + d * M[k, i, 0]
                    by = S[g] * V[k, i, 1] + d * M[k, i, 1]
                    W[g, i, 0] = X[g] + c * bx - sn * by
                    W[g, i, 1] = Y[g] + sn * bx + c * by
        return 0, 0, 0

    # modes 1, 2: rebuild the cell lists from scratch
    n_sweeps = rnd.shape[0] // N if mode == 1 else 1
    acc = 0
    tried = 0
    for sw in range(n_sweeps):
        for c in range(head.shape[0]):
            head[c] = -1
        for g in range(N):
            if placed[g]:
                cx = min(max(int((X[g] - B[B_X0]) / B[B_CELL]), 0), ncx - 1)
                cy = min(max(int((Y[g] - B[B_Y0]) / B[B_CELL]), 0), ncy - 1)
                nxt[g] = head[cx * ncy + cy]
                head[cx * ncy + cy] = g
        if mode == 2:
            for g in range(N):
                if placed[g] and _conflicts(g, X[g], Y[g], S[g], T[g], W[g], X, Y, S, T, W, NV,
                                            G, B, periodic, disk_mode, head, nxt, ncx, ncy,
                                            ka, kb):
                    acc += 1
            return acc, 0, 0
        for g in range(N):
            if not placed[g]:
                continue
            k = T[g]
            s = S[g]
            r = sw * N + g
            x = X[g] + step * (2.0 * rnd[r, 0] - 1.0)
            y = Y[g] + step * (2.0 * rnd[r, 1] - 1.0)
            th = TH[g] + rot[k] * (2.0 * rnd[r, 2] - 1.0)
            if periodic:
                if x < B[B_X0]:
                    x += Lx
                elif x >= B[B_X1]:
                    x -= Lx
            tried += 1
            if _try(g, x, y, th, s, k, Wc, X, Y, S, T, W, V, M, NV, G, B, periodic,
                    disk_mode, head, nxt, ncx, ncy, ka, kb):
                X[g] = x
                Y[g] = y
                TH[g] = th
                acc += 1
                for i in range(NV[k]):
                    W[g, i, 0] = Wc[i, 0]
                    W[g, i, 1] = Wc[i, 1]
            if s < scale:
                for f in range(2):
                    s2 = min(scale, s * (1.0 + (grow if f == 0 else 0.125 * grow)))
                    if _try(g, X[g], Y[g], TH[g], s2, k, Wc, X, Y, S, T, W, V, M, NV, G, B,
                            periodic, disk_mode, head, nxt, ncx, ncy, ka, kb):
                        S[g] = s2
                        for i in range(NV[k]):
                            W[g, i, 0] = Wc[i, 0]
                            W[g, i, 1] = Wc[i, 1]
                        break
    return acc, tried, 0
