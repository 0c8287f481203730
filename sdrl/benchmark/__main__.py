"""``python -m sdrl.benchmark`` (:mod:`sdrl.benchmark.cli`)."""

from __future__ import annotations

from sdrl.benchmark.cli import main

if __name__ == "__main__":
    raise SystemExit(main())
