"""The viscous operator next to a no-slip wall, on the exact steady channel flow (one evaluation,
hpc_sphdem/validation/wall_layers.py): with the flow continued exactly into the wall, every fluid
layer's viscous acceleration is the body force's opposite, -g (nu u'' for u = g y (L - y) / 2 nu).

The spin form and Lo & Shao reproduce nu lap u of a quadratic field exactly on the lattice (their
lattice sums are second moments, the normalisation sets them), so a departure there is a broken
operator; the central form's fourth moments leave 0.1 % at h = 1.7 dp. The solver's own
continuations (sph.wall_continuation: pairwise, the default, or Adami's mirror; Shepard spins)
are not held to -1 in the first layers here: their error there is the wall error that
benchmarks/wall_operator.py reports and docs/viscosity.md discusses (the pairwise one's, for
the spin form: tests/test_wall_continuation.py).
"""
from __future__ import annotations

import numpy as np
import pytest

from hpc_sphdem.validation.wall_layers import layer_accelerations


@pytest.mark.parametrize("form, tol", [("spin", 1e-3), ("lo_shao", 1e-3), ("central", 3e-3)])
def test_operator_is_exact_next_to_a_wall_with_the_exact_continuation(form, tol):
    acc = layer_accelerations(form, "exact")
    assert np.abs(acc + 1.0).max() < tol, acc


@pytest.mark.parametrize("continuation", ["pairwise", "mirror"])
def test_the_code_continuation_leaves_the_bulk_exact(continuation):
    # beyond the kernel's reach of the wall (layer 4 on, h = 1.7 dp) the solids play no part
    for form in ("spin", "central"):
        acc = layer_accelerations(form, continuation, layers=6)
        assert np.abs(acc[3:] + 1.0).max() < 1e-3, (form, acc)


def test_unknown_continuation_is_refused():
    with pytest.raises(ValueError, match="continuation"):
        layer_accelerations("spin", "code")
