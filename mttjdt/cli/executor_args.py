"""``--executor`` / ``--ray-address``: the options every study command that repeats seeds shares (``ablate``,
``sweep``), and the executor they ask for (:mod:`mttjdt.studies.executor`)."""

from __future__ import annotations

EXECUTOR_HELP = ("where the study's jobs run: local (default: one after another in this process) or ray (each "
                 "training, detection pass and scoring a Ray task with its CPUs declared; needs the [cluster] "
                 "extra). Results are the same for the same seeds and --threads")


def add_executor_args(p) -> None:
    """Add ``--executor`` and ``--ray-address`` to a study command's parser."""
    p.add_argument("--executor", choices=("local", "ray"), default="local", help=EXECUTOR_HELP)
    p.add_argument("--ray-address", default=None, metavar="ADDRESS",
                   help="with --executor ray: the cluster to join, as ray.init takes it (auto = the one `ray start "
                        "--head` started on this machine, HOST:PORT, or ray://HOST:10001); default: $RAY_ADDRESS, "
                        "else a local cluster started for this study and shut down after it")


def executor_from_args(args):
    """The executor of ``args`` (a context manager: a local Ray cluster started for it stops at its end)."""
    from mttjdt.studies.executor import make_executor

    return make_executor(args.executor, args.ray_address)


def task_threads(args) -> int:
    """Torch threads per task: ``--threads``, except that 0 (torch's default: every core) becomes 1 on Ray, where
    several tasks share a machine and each declares the CPUs it uses."""
    return args.threads if args.threads or args.executor == "local" else 1
