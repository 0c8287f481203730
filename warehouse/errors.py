"""Errors raised by the warehouse package; all derive from :class:`WarehouseError`."""

from __future__ import annotations


class WarehouseError(ValueError):
    """Root of every error the warehouse package raises on bad input."""


class LayoutError(WarehouseError):
    """A layout (file or object) is malformed; the message names the file, field or line."""


class ConfigError(WarehouseError):
    """An environment option has an invalid value; the message says what to change."""


class ActionError(WarehouseError):
    """An action is outside the action space."""


class ResetNeededError(WarehouseError, RuntimeError):
    """``step`` was called before ``reset`` or after the episode ended."""


class StateError(WarehouseError):
    """An engine snapshot does not fit the engine it is restored into; the message names the
    field."""
