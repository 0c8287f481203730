"""Time-limited searches run with Python's cyclic garbage collector paused.

A search allocates hundreds of thousands of small acyclic objects (heap entries, parent
links, safe intervals). Their survivors trigger full collections, and in a long-lived
process with a large heap (a test session, a trainer with torch loaded) one full collection
pauses for 0.1-0.3 s, which a search cannot see coming and so overruns its time limit by.
Reference counting still frees everything a search drops; only cycles wait, and the
collector resumes, as it was, when the outermost paused call returns.
"""

from __future__ import annotations

import functools
import gc
from collections.abc import Callable
from typing import ParamSpec, TypeVar

P = ParamSpec("P")
R = TypeVar("R")


def without_gc(search: Callable[P, R]) -> Callable[P, R]:
    """``search`` with the cyclic collector paused while it runs (nested calls keep it paused)."""

    @functools.wraps(search)
    def paused(*args: P.args, **kwargs: P.kwargs) -> R:
        if not gc.isenabled():
            return search(*args, **kwargs)
        gc.disable()
        try:
            return search(*args, **kwargs)
        finally:
            gc.enable()

    return paused
