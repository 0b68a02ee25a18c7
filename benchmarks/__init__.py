"""passivearm benchmark suite: ``python -m benchmarks --out bench-out/``.

See docs/performance.md.
"""
