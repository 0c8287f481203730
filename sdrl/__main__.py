"""``python -m sdrl`` is ``python -m sdrl.train``."""

from __future__ import annotations

from sdrl.train import main

raise SystemExit(main())
