"""Errors raised by the sdrl package; all derive from :class:`SdrlError`."""

from __future__ import annotations


class SdrlError(ValueError):
    """Root of every error the sdrl package raises on bad input."""


class DataError(SdrlError):
    """An expert dataset is missing, malformed or does not match the environment."""


class GenerationError(SdrlError):
    """Expert generation cannot start or continue (bad settings, unwritable output, ...)."""


class PartialLocked(GenerationError):
    """Another live generator holds the partial folder of the dataset."""


class TrainConfigError(SdrlError):
    """A training or evaluation setting is invalid; the message names the flag to change."""


class CheckpointError(SdrlError):
    """A checkpoint or run directory is missing, unreadable or does not fit the environment."""
