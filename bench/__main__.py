"""
Run every benchmark and print its report: ``make bench``.

Each benchmark measures what it compares in one run and reports ratios, because the
machines this runs on are shared and absolute times move with their load.
"""

import importlib
import sys

BENCHMARKS = ('bench.compute', 'bench.latency', 'bench.cpu', 'bench.bus_load',
              'bench.motion_profile')


def main() -> int:
    """Run the benchmarks in order; a failing one is reported and makes the exit code 1."""
    failed = 0
    for name in BENCHMARKS:
        print(f'== {name} ==', flush=True)
        try:
            print(importlib.import_module(name).run(), flush=True)
        except Exception as error:  # report and go on: one broken bench hides no other
            print(f'FAILED: {type(error).__name__}: {error}', flush=True)
            failed += 1
        print(flush=True)
    return 1 if failed else 0


if __name__ == '__main__':
    sys.exit(main())
