"""``mttjdt bench {eval,tracker,model}``: speed benchmarks that print numbers (speed targets live here, not in tests).

Each benchmark is its own module (``mttjdt/cli/bench_<name>.py``) with ``register(subparsers)`` / ``run(args)``.
"""

from __future__ import annotations

import importlib

BENCHMARKS = ("eval", "tracker", "model")


def register(subparsers) -> None:
    parser = subparsers.add_parser("bench", help="speed benchmarks (eval, tracker, model)")
    sub = parser.add_subparsers(dest="bench", metavar="BENCHMARK")
    for name in BENCHMARKS:
        try:
            module = importlib.import_module(f"mttjdt.cli.bench_{name}")
        except ModuleNotFoundError as exc:
            if exc.name == f"mttjdt.cli.bench_{name}":
                continue
            raise
        module.register(sub)
    parser.set_defaults(run=lambda args: (parser.print_help(), 2)[1])
