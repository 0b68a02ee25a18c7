"""Entry point: ``python -m benchmarks [--out DIR] [--quick]``."""

from benchmarks.run import main

raise SystemExit(main())
