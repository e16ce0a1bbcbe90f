"""Exceptions of the belief core."""


class BeliefError(ValueError):
    """Invalid belief-function input: the message names the offending field and why."""
