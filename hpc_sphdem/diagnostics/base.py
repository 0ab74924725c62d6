"""The diagnostics protocol: what a scene's diagnostics may do during a run.

A scene attaches one :class:`Diagnostics` (``Scene.diagnostics``; none: this base, which does
nothing); the run loop (simulation.py) calls every hook, so a diagnostics class overrides only
what it needs:

* ``row(sim, base)``: extra columns of the time-series row (``base``: the row so far);
* ``check(sim)``: a guard of its own, raising ``simulation.RunFailed`` to stop the run failed;
* ``should_stop(sim)``: an end reason (str) to stop the run early as finished, or None;
* ``state_arrays()`` / ``load_state_arrays(arrays)``: its own state, saved in the checkpoint (as
  ``diag_<name>``) and restored from it, so that a resumed run records what an uninterrupted one
  would;
* ``finalize(sim, run_file, end_reason)``: its summary attributes in run.h5.

Diagnostics read the solver's state; they never advance it (an import-linter contract keeps
diagnostics/ from importing the kernels, the solver or the run loop).
"""
from __future__ import annotations


class Diagnostics:
    """No extra columns, guards, stops, state or summary: the base every scene's diagnostics
    extends, and what a scene without its own gets."""

    def row(self, sim, base=None) -> dict:
        return {}

    def check(self, sim) -> None:
        return None

    def should_stop(self, sim) -> str | None:
        return None

    def state_arrays(self) -> dict:
        return {}

    def load_state_arrays(self, arrays: dict) -> None:
        return None

    def finalize(self, sim, run_file, end_reason: str) -> None:
        return None
