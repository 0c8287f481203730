"""Benchmarks run by ``tools/bench.py``; each module exposes ``main(argv) -> int``."""
