"""``mttjdt bench {eval,tracker,model}``: speed benchmarks that print numbers (speed targets live here, not in tests).

Each benchmark is its own module (``mttjdt/cli/bench_<name>.py``) with ``register(subparsers)`` / ``run(args)``.
"""

from __future__ import annotations

BENCHMARKS = ("eval", "tracker", "model", "layers")


def register(subparsers) -> None:
    parser = subparsers.add_parser("bench", help="speed benchmarks (eval, tracker, model, layers)")
    from mttjdt.cli import register_modules

    sub = parser.add_subparsers(dest="bench", metavar="BENCHMARK")
    register_modules(sub, [f"mttjdt.cli.bench_{name}" for name in BENCHMARKS])
    parser.set_defaults(run=lambda args: (parser.print_help(), 2)[1])
