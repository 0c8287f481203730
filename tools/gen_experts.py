"""Generate replay-verified expert datasets with the planners: :mod:`sdrl.gen_experts`.

``python tools/gen_experts.py --scenario dynamic --episodes 200 --out DATA_DIR``;
``--help`` lists every flag.
"""

from __future__ import annotations

from sdrl.gen_experts import main

if __name__ == "__main__":
    raise SystemExit(main())
