"""Measurements of the code itself (throughput, planner and training speed, the ablation),
run by ``tools/bench.py``; each module exposes ``main(argv) -> int``. Held-out scoring of
methods is :mod:`sdrl.benchmark`, a different thing."""
