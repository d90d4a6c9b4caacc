"""The ``mttjdt`` command line.

Each subcommand lives in its own module of this package with two functions: ``register(subparsers)`` adds its
parser (and must import nothing heavy), and ``run(args) -> int`` does the work, translating the argparse namespace
into library calls and config dataclasses. ``main`` turns every :class:`~mttjdt.errors.MttjdtError` (bad input)
into one ``error: ...`` line and exit code 2, with no traceback.
"""

from __future__ import annotations

import argparse
import importlib
import sys
import warnings

from mttjdt import __version__
from mttjdt.errors import MttjdtError

#: Subcommand modules, in the order ``--help`` lists them.
SUBCOMMANDS = (
    "demo",
    "synth",
    "characterize",
    "train",
    "track",
    "track_dets",
    "eval",
    "export",
    "view",
    "ablate",
    "analyze",
    "sweep",
    "report",
    "models",
    "bench",
)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="mttjdt",
        description="MTTJDT workbench: UAV multi-object tracking with joint detection and tracking.",
    )
    parser.add_argument("--version", action="version", version=f"mttjdt {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    register_modules(sub, [f"mttjdt.cli.{name}" for name in SUBCOMMANDS])
    return parser


def register_modules(subparsers, module_names) -> None:
    """Import each subcommand module and let it add its parser; a module that does not exist is skipped."""
    for qualified in module_names:
        try:
            module = importlib.import_module(qualified)
        except ModuleNotFoundError as exc:
            if exc.name == qualified:
                continue
            raise
        module.register(subparsers)


#: A package that is not in the core install -> the extra of pyproject.toml that brings it.
_EXTRA_OF = {"torch": "model", "torchvision": "model", "onnx": "onnx", "onnxscript": "onnx", "onnxruntime": "onnx",
             "openvino": "openvino", "rerun": "viewer", "matplotlib": "plots", "jupyterlab": "lab",
             "ipywidgets": "lab", "ray": "cluster", "nncf": "openvino"}


def _is_terminal(stream) -> bool:
    try:
        return bool(stream.isatty())
    except (AttributeError, ValueError):
        return False


def _format_warning(message, category, filename, lineno, line=None):
    return f"warning: {message}\n"


def main(argv: list[str] | None = None) -> int:
    warnings.formatwarning = _format_warning
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "run", None):
        parser.print_help()
        return 2
    if hasattr(args, "no_progress") and not _is_terminal(sys.stderr):
        args.no_progress = True  # progress bars only for a person watching a terminal, not in logs or pipes
    try:
        return int(args.run(args) or 0)
    except MttjdtError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    except ModuleNotFoundError as exc:
        extra = _EXTRA_OF.get((exc.name or "").split(".")[0])
        if extra is None:
            raise
        print(f"error: mttjdt {args.command} needs {exc.name}, which comes with the [{extra}] extra: "
              f"pip install 'mttjdt[{extra}]'", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:
        # the reader of our output went away (`mttjdt ... | head -1`): stop quietly, as Unix tools do; point stdout
        # at /dev/null so that the interpreter's final flush does not raise again
        import os

        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 141


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
