"""The installed distribution: its version, its extras, and the error when an extra is missing.

``pip install sdrl-warehouse`` holds the envs, the layouts and the grid planners; the extras
of ``pyproject.toml`` add the rest (``docs/reliability.md#installing``). A module that needs
an extra's package either refuses to import without it (:func:`require`, for ``sdrl``
as a whole) or imports it in a ``try`` and binds :func:`absent_module` when it is missing,
so that its package still imports and only the feature that uses it fails, naming the extra.
"""

from __future__ import annotations

import importlib.metadata
import importlib.util
import sys
from types import TracebackType
from typing import Any

from warehouse.errors import WarehouseError

DISTRIBUTION = "sdrl-warehouse"
"""The name ``pip`` installs the three packages under."""


def _installed_version() -> str:
    try:
        return importlib.metadata.version(DISTRIBUTION)
    except importlib.metadata.PackageNotFoundError:  # the sources on sys.path, never installed
        return "0+unknown"


VERSION = _installed_version()
"""``__version__`` of ``warehouse``, ``planners`` and ``sdrl``: the installed metadata, which
pip writes from ``pyproject.toml``."""
EXTRAS: dict[str, tuple[str, ...]] = {
    "train": ("torch", "tensorboard", "minari", "h5py", "matplotlib"),
    "ompl": ("ompl",),
    "viewer": ("rerun", "matplotlib"),
    "ray": ("ray",),
    "onnx": ("onnx", "onnxscript", "onnxruntime"),
    "sb3": ("stable_baselines3",),
}
"""The modules each extra of ``pyproject.toml`` makes importable."""


class MissingExtraError(WarehouseError, ImportError):
    """A feature was used whose extra is not installed; the message is the pip command.

    It is an ``ImportError`` for code that tests for optional packages, and a
    :class:`WarehouseError` so that every command line prints it as its one error line.
    """


def missing_extra(extra: str, feature: str) -> MissingExtraError:
    """The error for ``feature`` (a phrase such as ``"sdrl"``) when ``extra`` is missing."""
    return MissingExtraError(f"{feature} needs the {extra!r} extra: "
                             f"pip install '{DISTRIBUTION}[{extra}]'")


def installed(module: str) -> bool:
    """Whether ``module`` can be imported, found without importing it."""
    if module in sys.modules:
        return sys.modules[module] is not None  # None: import blocked
    try:
        return importlib.util.find_spec(module) is not None
    except ModuleNotFoundError:  # an import hook that hides the module refuses it outright
        return False


def require(extra: str, feature: str) -> None:
    """Refuse ``feature`` unless every module of ``extra`` is installed.

    Raises:
        MissingExtraError: naming the extra. Left uncaught (a module that refuses to import
            under a command), it is printed as its one line, not as a traceback.
    """
    if not all(installed(module) for module in EXTRAS[extra]):
        _show_uncaught_as_one_line()
        raise missing_extra(extra, feature)


def _show_uncaught_as_one_line() -> None:
    """Print an uncaught :class:`MissingExtraError` as its message; others as before.

    A command whose module refuses to import dies before its own error handling exists, and
    the traceback through the import chain would hide the one line that says what to do.
    """
    previous = sys.excepthook
    if getattr(previous, "shows_missing_extras", False):
        return

    def hook(kind: type[BaseException], error: BaseException,
             trace: TracebackType | None) -> None:
        if isinstance(error, MissingExtraError):
            print(error, file=sys.stderr)
        else:
            previous(kind, error, trace)

    hook.shows_missing_extras = True  # type: ignore[attr-defined]
    sys.excepthook = hook


class _AbsentModule:
    """Stands in for a module of a missing extra.

    Names read from it are stand-ins too, so a module can still build its tables and
    subclass the module's classes at import; calling any of them, or creating an instance
    of such a subclass, raises the :class:`MissingExtraError`.
    """

    def __init__(self, name: str, error: MissingExtraError) -> None:
        self._name = name
        self._error = error

    def __getattr__(self, attr: str) -> Any:
        if attr.startswith("__"):  # probes by copy, pickle and inspect get the usual answer
            raise AttributeError(attr)
        return _AbsentModule(f"{self._name}.{attr}", self._error)

    def __call__(self, *args: Any, **kwargs: Any) -> Any:
        raise self._error

    def __mro_entries__(self, bases: tuple[Any, ...]) -> tuple[type, ...]:
        error = self._error

        class Unusable:
            def __init__(self, *args: Any, **kwargs: Any) -> None:
                raise error

        return (Unusable,)

    def __repr__(self) -> str:
        return f"<{self._name}: {self._error}>"


def absent_module(extra: str, feature: str) -> Any:
    """A stand-in for a missing module of ``extra``: any use raises the error naming it."""
    return _AbsentModule(extra, missing_extra(extra, feature))
