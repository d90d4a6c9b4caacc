"""Where a study's jobs run: one after another in this process (:class:`LocalExecutor`, the default) or as Ray tasks
on a cluster (:class:`RayExecutor`, ``--executor ray``).

A study (``ablate``, ``sweep``) cuts its work into :class:`Task` objects: one training per (configuration, seed),
one detection pass per model or per (level, seed), one scoring per (run, tracker). A task's function writes files
into the output folders it is handed and returns a small picklable value (metrics, facts). The study's driver --
the process that called :meth:`Executor.run` -- decides what is already done (the stage manifests), submits the
rest, and records each task's result as it finishes; only the driver writes the study's folders:

* locally, the function is handed the real output folders, exactly as before executors existed (an interrupted
  training resumes from its ``last.pt``);
* on Ray, it runs in a worker with node-local scratch folders instead; the worker sends the files back with the
  value, and the driver writes them into the real folders, each atomically, before the stage's manifest says
  ``done``. A worker that dies mid-task leaves nothing in the study's folders and is retried by Ray
  (``max_retries``); its result is recorded once, when an attempt succeeds. A resumable task (a training) keeps its
  scratch folder between attempts on the same node, so a retry continues from the last checkpoint there.

Ray conventions apply as its users know them: ``address=None`` connects to the cluster named by ``RAY_ADDRESS``
or else starts a local one for the duration of the study (``ray.init(address="local")``: never a cluster that a
``ray start`` on this machine may have left behind); ``"auto"`` joins the cluster started on this machine by
``ray start --head``; ``"ray://host:10001"`` connects through Ray Client. Each task declares its CPUs
(``num_cpus``), which is how Ray packs tasks onto nodes. Inputs (the training and evaluation splits, the output
folder that later stages read) are read by path, so on a cluster of several machines they must be at the same path
on every node -- a shared filesystem, as Ray Tune's ``storage_path`` needs -- and every node needs mttjdt installed
in the Python that runs its workers.
"""

from __future__ import annotations

import contextlib
import hashlib
import os
import shutil
import tempfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Iterable, Iterator, Protocol

from mttjdt.errors import InputError
from mttjdt.fileio import atomic_write_bytes

__all__ = ["Task", "Executor", "LocalExecutor", "RayExecutor", "EXECUTORS", "make_executor", "RAY_INSTALL_HINT"]

#: The executors a study command accepts (``--executor``).
EXECUTORS = ("local", "ray")
#: What to run when ``--executor ray`` is asked for and Ray is not installed.
RAY_INSTALL_HINT = "pip install 'mttjdt[cluster]'"
#: Ray's own default: a task whose worker process dies is resubmitted this many times before the study fails.
DEFAULT_MAX_RETRIES = 3


@dataclass(frozen=True)
class Task:
    """One job of a study.

    ``fn(out_dirs, *args)`` writes its files under the folders ``out_dirs`` (a tuple, one per entry of
    ``outputs``, same order) and returns a picklable value. ``key`` names the task in the study (unique per
    :meth:`Executor.run` call; also the name of its node-local scratch folder on Ray, so it must be a short string
    made of path-safe characters). ``num_cpus``: the CPUs it uses (Ray schedules by it; locally it is a note).
    ``resumable``: on Ray, a retry on the same node finds the previous attempt's files in its scratch folders (a
    training continues from its last checkpoint); otherwise every attempt starts from empty folders.
    """

    key: str
    fn: Callable[..., Any]
    outputs: tuple[Path, ...]
    args: tuple = ()
    num_cpus: float = 1.0
    resumable: bool = False

    def __post_init__(self):
        object.__setattr__(self, "outputs", tuple(Path(p) for p in self.outputs))
        if not self.key or any(c in self.key for c in "/\\\0") or self.key in (".", ".."):
            raise ValueError(f"a task key must be a non-empty path-safe name, got {self.key!r}")
        if self.num_cpus <= 0:
            raise ValueError(f"task {self.key}: num_cpus must be > 0, got {self.num_cpus}")


class Executor(Protocol):
    """Runs tasks and yields ``(task, value)`` as each finishes (any order), with the task's files already in its
    output folders."""

    name: str

    def run(self, tasks: Iterable[Task], desc: str = "", progress: bool = True) -> Iterator[tuple[Task, Any]]: ...


def _check_unique(tasks: list[Task]) -> None:
    seen: set[str] = set()
    for t in tasks:
        if t.key in seen:
            raise ValueError(f"two tasks share the key {t.key!r}")
        seen.add(t.key)


class LocalExecutor:
    """Every task in this process, in the order given: the function writes straight into the real folders."""

    name = "local"

    def run(self, tasks: Iterable[Task], desc: str = "", progress: bool = True) -> Iterator[tuple[Task, Any]]:
        from tqdm.auto import tqdm

        tasks = list(tasks)
        _check_unique(tasks)
        for task in tqdm(tasks, desc=desc or None, disable=not progress or not tasks):
            for d in task.outputs:
                d.mkdir(parents=True, exist_ok=True)
            yield task, task.fn(task.outputs, *task.args)

    def close(self) -> None:
        pass

    def __enter__(self):
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def _scratch_root() -> Path:
    return Path(tempfile.gettempdir()) / "mttjdt-ray"


def _scratch_name(task: Task) -> str:
    """The task's node-local scratch folder: its key, and a digest of where its files go (two studies with the same
    task keys never share one)."""
    digest = hashlib.sha1("\0".join(str(p.resolve()) for p in task.outputs).encode()).hexdigest()[:10]
    return f"{task.key}-{digest}"


def _run_in_scratch(fn: Callable[..., Any], args: tuple, n_outputs: int, name: str, resumable: bool
                    ) -> tuple[Any, dict[tuple[int, str], bytes]]:
    """The body of every Ray task: run ``fn`` on node-local scratch folders and return ``(value, files)`` with
    ``files[(output index, path relative to that output)] = bytes``."""
    scratch = _scratch_root() / name
    if scratch.exists() and not resumable:
        shutil.rmtree(scratch)
    dirs = tuple(scratch / str(i) for i in range(n_outputs))
    for d in dirs:
        d.mkdir(parents=True, exist_ok=True)
    value = fn(dirs, *args)
    files: dict[tuple[int, str], bytes] = {}
    for i, d in enumerate(dirs):
        for p in sorted(d.rglob("*")):
            if p.is_symlink() or not p.is_file():
                continue
            if p.name.startswith(".") and p.name.endswith(".tmp"):  # an atomic write's leftover
                continue
            files[(i, p.relative_to(d).as_posix())] = p.read_bytes()
    shutil.rmtree(scratch, ignore_errors=True)
    return value, files


@dataclass
class RayExecutor:
    """Tasks as Ray tasks (one per :class:`Task`, ``num_cpus`` declared, ``max_retries`` on a dead worker).

    ``address``: as :func:`ray.init` takes it (None: ``RAY_ADDRESS``, else a new local cluster; ``"auto"``; a
    ``host:port``; ``ray://host:10001``). ``num_cpus``: CPUs of a local cluster started here (None: all of this
    machine's); ignored when joining a cluster. ``init_kwargs``: more :func:`ray.init` arguments (tests pass
    ``_temp_dir`` and similar). Use as a context manager: a local cluster started here is shut down at the end.
    """

    address: str | None = None
    num_cpus: int | None = None
    max_retries: int = DEFAULT_MAX_RETRIES
    init_kwargs: dict[str, Any] = field(default_factory=dict)
    name: str = "ray"

    def __post_init__(self):
        try:
            import ray
        except ImportError:
            raise InputError(f"--executor ray needs Ray, which comes with the [cluster] extra: {RAY_INSTALL_HINT}"
                             ) from None
        if self.max_retries < 0:
            raise ValueError(f"max_retries must be >= 0, got {self.max_retries}")
        self._ray = ray
        self._started_here = False

    def init_arguments(self) -> dict[str, Any]:
        """What :meth:`_connect` hands :func:`ray.init`."""
        address = self.address
        if address is None:  # none given: $RAY_ADDRESS, else a new local cluster (never a stale one ray start left)
            address = os.environ.get("RAY_ADDRESS") or "local"
        kwargs: dict[str, Any] = dict(address=address, include_dashboard=False, log_to_driver=False)
        if address == "local" and self.num_cpus is not None:
            kwargs["num_cpus"] = self.num_cpus
        kwargs.update(self.init_kwargs)
        return kwargs

    def _connect(self) -> None:
        ray = self._ray
        if ray.is_initialized():  # a cluster the caller connected to already (Ray Tune does the same)
            return
        kwargs = self.init_arguments()
        try:
            ray.init(**kwargs)
        except ConnectionError as exc:
            raise InputError(f"could not join the Ray cluster at {kwargs['address']!r}: {exc}") from None
        self._started_here = True

    def close(self) -> None:
        if self._started_here and self._ray.is_initialized():
            self._ray.shutdown()
        self._started_here = False

    def __enter__(self):
        self._connect()
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def cluster_cpus(self) -> float:
        """CPUs the cluster has in all (what the biggest task may ask for)."""
        self._connect()
        return float(self._ray.cluster_resources().get("CPU", 0.0))

    def run(self, tasks: Iterable[Task], desc: str = "", progress: bool = True) -> Iterator[tuple[Task, Any]]:
        from tqdm.auto import tqdm

        ray = self._ray
        tasks = list(tasks)
        _check_unique(tasks)
        if not tasks:
            return
        self._connect()
        total_cpus = self.cluster_cpus()
        for t in tasks:
            if t.num_cpus > total_cpus:
                raise InputError(f"task {t.key} needs {t.num_cpus:g} CPUs but the Ray cluster has {total_cpus:g} in "
                                 "all (lower --threads, or --workers for a synthesis)")
        remote = ray.remote(_run_in_scratch)
        pending = {}
        for t in tasks:
            ref = remote.options(num_cpus=t.num_cpus, max_retries=self.max_retries, name=f"mttjdt:{t.key}").remote(
                t.fn, t.args, len(t.outputs), _scratch_name(t), t.resumable)
            pending[ref] = t
        with tqdm(total=len(tasks), desc=desc or None, disable=not progress) as bar:
            try:
                while pending:
                    done, _ = ray.wait(list(pending), num_returns=1)
                    task = pending.pop(done[0])
                    try:
                        value, files = ray.get(done[0])
                    except ray.exceptions.RayTaskError as exc:  # the task's own exception: raise it as it was
                        cause = getattr(exc, "cause", None)
                        raise (cause if isinstance(cause, Exception) else exc) from None
                    for (i, rel), data in sorted(files.items()):
                        atomic_write_bytes(task.outputs[i] / rel, data)
                    for d in task.outputs:
                        d.mkdir(parents=True, exist_ok=True)
                    bar.update(1)
                    yield task, value
            finally:
                for ref in pending:  # a failure (or the caller stopping early): nothing more is needed
                    with contextlib.suppress(Exception):
                        ray.cancel(ref, force=True)


def make_executor(kind: str = "local", address: str | None = None, num_cpus: int | None = None):
    """The executor a command's ``--executor`` / ``--ray-address`` ask for (use it as a context manager)."""
    if kind not in EXECUTORS:
        raise InputError(f"--executor must be one of {list(EXECUTORS)}, got {kind!r}")
    if kind == "local":
        if address is not None:
            raise InputError("--ray-address needs --executor ray")
        return LocalExecutor()
    return RayExecutor(address=address, num_cpus=num_cpus)
