"""The one interface the campaign CLI runs jobs through, whatever runs them.

``campaign submit`` / ``resubmit`` choose the jobs (:mod:`..submit`), then hand them to an
executor: :meth:`Executor.dry_run` for ``--dry-run``, :meth:`Executor.submit` otherwise. Before
choosing, the job states are reconciled (:func:`..states.collect`) with the executor's
:meth:`Executor.live` view of the jobs a scheduler holds.
"""
from __future__ import annotations

from abc import ABC, abstractmethod
from pathlib import Path

from ..spec import Campaign
from ..states import SchedulerInfo


class Executor(ABC):
    """Runs chosen jobs (index records) of a campaign whose job folders live in ``cdir``.

    ``args`` is the parsed ``submit``/``resubmit`` command line: each executor reads the options
    that concern it (``--jobs``, ``--launcher``, ``--profile``, ``--throttle``, ...) and
    ``args.resubmit``, ``args.quiet``.
    """

    name: str       # "local", "slurm": the ``launch.executor`` recorded in state.json

    @abstractmethod
    def dry_run(self, camp: Campaign, cdir: Path, chosen: list[dict], args) -> None:
        """Print what :meth:`submit` would do with ``chosen`` (possibly empty); write nothing."""

    @abstractmethod
    def submit(self, camp: Campaign, cdir: Path, chosen: list[dict], args) -> int:
        """Run or queue ``chosen`` (not empty; the job folders exist); return the command's exit
        code (0 ok, 1 some jobs failed or timed out, 130 interrupted)."""

    @abstractmethod
    def live(self, ids: list[str]) -> tuple[dict[str, SchedulerInfo] | None, str | None]:
        """The scheduler's view of the active Slurm jobs ``ids`` for state reconciliation:
        ({id: info}, None), or (None, a note for the user) when it cannot be asked, or
        (None, None) when this executor has no reason to ask."""


def say(args, text: str) -> None:
    """Print unless ``--quiet``."""
    if not getattr(args, "quiet", False):
        print(text)
