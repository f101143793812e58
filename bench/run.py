"""``make bench``: run every ``bench/bench_*.py`` and print one ``BENCH <name> <value> <unit>`` line
per figure (each the median of several runs), then whatever tables the benchmarks print.

Each benchmark module exposes ``run() -> list[tuple[str, float, str]]``. Numerical work is pinned
to one thread (one core) before numpy is imported, and glibc keeps freed large blocks for reuse, as
in the worker processes (``worker/allocator.py``).
"""

from __future__ import annotations

import importlib.util
import os
import sys
import traceback
from pathlib import Path

for var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(var, "1")

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent))
from worker.allocator import keep_freed_memory  # noqa: E402

# The engine runs in worker processes, which keep freed large blocks for reuse (worker/allocator.py);
# the benchmarks run as they do. bench_hip also reports its main figures without it.
keep_freed_memory()


def main(selected: list[str]) -> int:
    sys.path.insert(0, str(HERE.parent))
    figures: list[tuple[str, float, str]] = []
    failures = 0
    for path in sorted(HERE.glob("bench_*.py")):
        if selected and not any(s in path.stem for s in selected):
            continue
        print(f"== {path.stem}", flush=True)
        spec = importlib.util.spec_from_file_location(path.stem, path)
        module = importlib.util.module_from_spec(spec)
        try:
            spec.loader.exec_module(module)
            results = module.run()
        except Exception:  # noqa: BLE001 - one broken benchmark must not hide the others
            traceback.print_exc()
            failures += 1
            continue
        for name, value, unit in results:
            print(f"BENCH {name} {value:.4g} {unit}", flush=True)
        figures += results
    print("\n== summary")
    for name, value, unit in figures:
        print(f"BENCH {name} {value:.4g} {unit}")
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
