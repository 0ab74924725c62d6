"""Errors of the campaign manager: one line, naming the campaign case and key; the CLI maps them
to exit code 2 without a traceback."""
from __future__ import annotations


class CampaignError(ValueError):
    """A malformed campaign file or an invalid case. ``str(err)`` is a single line."""

    def __init__(self, message: str):
        super().__init__(one_line(message))


def one_line(message: object) -> str:
    """Collapse whitespace (newlines included) so an error always prints as one line."""
    text = " ".join(str(message).split())
    return text if len(text) <= 400 else text[:397] + "..."
