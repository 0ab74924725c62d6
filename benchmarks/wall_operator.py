"""The viscous operator at a no-slip wall: each fluid layer's viscous acceleration in the exact
steady channel flow, one evaluation (hpc_sphdem/validation/wall_layers.py), in units of the body
force (exact: -1 at every layer), for each viscous form, with the solver's continuations of the
flow into the wall (sph.wall_continuation: "pairwise", the default, and "mirror") and with the
exact one ("exact").

    python benchmarks/wall_operator.py [--n 20] [--layers 5] [--h 1.5,1.7,2.0]
                                       [--forms spin,central,lo_shao]

"exact" rows that depart from -1 are the fluid operator's error next to a wall; the difference
between a "pairwise" or "mirror" row and its "exact" row is the continuation's (and for the spin
form the Shepard spins'). Takes seconds per row after the first compile.
"""
from __future__ import annotations

import argparse
import os
import time

os.environ.setdefault("NUMBA_NUM_THREADS", "1")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=20, help="particles across the gap")
    ap.add_argument("--layers", type=int, default=5)
    ap.add_argument("--h", default="1.5,1.7,2.0", help="h / dp values, comma-separated")
    ap.add_argument("--forms", default="spin,central,lo_shao")
    args = ap.parse_args(argv)
    from hpc_sphdem.validation.wall_layers import CONTINUATIONS, layer_accelerations

    hs = [float(v) for v in args.h.split(",")]
    head = " ".join(f"layer {k + 1:d}" for k in range(args.layers))
    print(f"viscous acceleration / body force by fluid layer (exact -1), n = {args.n}")
    print(f"{'form':8s} {'h/dp':>5s} {'continuation':12s} {head}   worst")
    t0 = time.time()
    for form in args.forms.split(","):
        for h in hs:
            for cont in CONTINUATIONS:
                acc = layer_accelerations(form, cont, n=args.n, layers=args.layers, h_factor=h)
                worst = float(abs(acc + 1.0).max())
                cells = " ".join(f"{v:+7.4f}" for v in acc)
                print(f"{form:8s} {h:5.2f} {cont:12s} {cells}   {100 * worst:6.2f} %")
    print(f"({time.time() - t0:.0f} s)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
