"""mttjdt.studies.executor: tasks run here or on Ray give the same study files; a killed Ray worker's task is retried
and counted once; only the driver writes the study's folders."""

from __future__ import annotations

import dataclasses
import json
import os
import signal
import sys
import tempfile
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

import test_ablate
from mttjdt.cli import main
from mttjdt.errors import InputError
from mttjdt.studies import ablate
from mttjdt.studies.ablate import AblationConfig, Budget, run_ablation
from mttjdt.studies.executor import LocalExecutor, RayExecutor, Task, make_executor
from test_ablate import TINY_MODEL, TINY_TRAIN, FakeStages, _fake_split, _fake_variants, make_tiny_split


def _write_pid(out_dirs, text):
    (out_dirs[0] / "a.txt").write_text(text)
    (out_dirs[0] / "sub").mkdir(exist_ok=True)
    (out_dirs[0] / "sub" / "b.bin").write_bytes(bytes(range(7)))
    return {"text": text, "pid": os.getpid()}


def test_local_executor_runs_in_order_into_the_real_folders(tmp_path):
    tasks = [Task(f"t{i}", _write_pid, (tmp_path / f"o{i}",), (f"x{i}",)) for i in range(3)]
    got = list(LocalExecutor().run(tasks, progress=False))
    assert [t.key for t, _ in got] == ["t0", "t1", "t2"]
    assert [v["text"] for _, v in got] == ["x0", "x1", "x2"] and {v["pid"] for _, v in got} == {os.getpid()}
    assert (tmp_path / "o2" / "a.txt").read_text() == "x2" and (tmp_path / "o1" / "sub" / "b.bin").read_bytes() == \
        bytes(range(7))
    assert list(LocalExecutor().run([], progress=False)) == []


@pytest.mark.parametrize("key", ["", "a/b", "..", "x\\y"])
def test_task_keys_must_be_path_safe(key, tmp_path):
    with pytest.raises(ValueError, match="key"):
        Task(key, _write_pid, (tmp_path,))


def test_duplicate_keys_and_bad_cpu_counts_are_refused(tmp_path):
    with pytest.raises(ValueError, match="num_cpus"):
        Task("a", _write_pid, (tmp_path,), num_cpus=0)
    with pytest.raises(ValueError, match="share the key"):
        list(LocalExecutor().run([Task("a", _write_pid, (tmp_path,), ("1",)),
                                  Task("a", _write_pid, (tmp_path,), ("2",))], progress=False))


def test_make_executor_checks_its_arguments():
    assert make_executor("local").name == "local"
    with pytest.raises(InputError, match="--executor"):
        make_executor("dask")
    with pytest.raises(InputError, match="--ray-address needs --executor ray"):
        make_executor("local", "auto")


def test_without_ray_the_cli_says_how_to_install_it(monkeypatch, tmp_path, capsys):
    monkeypatch.setitem(sys.modules, "ray", None)  # import ray -> ImportError, as without the extra
    with pytest.raises(InputError, match=r"pip install 'mttjdt\[cluster\]'"):
        make_executor("ray")
    train, val = _fake_split(tmp_path / "train"), _fake_split(tmp_path / "val")
    for argv in (["ablate", "--train", str(train), "--val", str(val), "--out", str(tmp_path / "ab")],
                 ["sweep", "size", "--out", str(tmp_path / "sw")]):
        assert main(argv + ["--executor", "ray", "--no-progress"]) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and "pip install 'mttjdt[cluster]'" in err
    assert not (tmp_path / "ab").exists() and not (tmp_path / "sw").exists()  # nothing started


def test_with_no_address_ray_address_is_joined_else_a_new_local_cluster_starts(monkeypatch):
    pytest.importorskip("ray")
    monkeypatch.delenv("RAY_ADDRESS", raising=False)
    # never ray.init(address=None): that would join whatever cluster a `ray start` on this machine left behind
    assert RayExecutor(num_cpus=2).init_arguments()["address"] == "local"
    assert RayExecutor(num_cpus=2).init_arguments()["num_cpus"] == 2
    monkeypatch.setenv("RAY_ADDRESS", "10.0.0.5:6379")
    kw = RayExecutor(num_cpus=2).init_arguments()
    assert kw["address"] == "10.0.0.5:6379" and "num_cpus" not in kw  # a cluster's CPUs are its own
    kw = RayExecutor(address="auto").init_arguments()
    assert kw["address"] == "auto" and "num_cpus" not in kw


# ---------------------------------------------------------------------------------------------------------------
# on a Ray cluster started by the tests, on this machine, at 127.0.0.1
# ---------------------------------------------------------------------------------------------------------------

ray = pytest.importorskip("ray", reason="Ray is the [cluster] extra (make venv installs it)")


@pytest.fixture(scope="module")
def ray_cluster():
    # the test modules' own classes and functions travel by value (a worker cannot import a test file)
    for module in (sys.modules[__name__], test_ablate):
        ray.cloudpickle.register_pickle_by_value(module)
    temp = tempfile.mkdtemp(prefix="ray", dir="/tmp")  # short: Ray's socket paths must stay under ~100 chars
    ray.init(address="local", num_cpus=2, include_dashboard=False, log_to_driver=False, _node_ip_address="127.0.0.1",
             object_store_memory=200 * 2 ** 20, _temp_dir=temp)
    yield
    ray.shutdown()


def test_ray_executor_returns_the_files_to_the_driver(ray_cluster, tmp_path):
    tasks = [Task(f"t{i}", _write_pid, (tmp_path / f"o{i}",), (f"x{i}",)) for i in range(3)]
    with RayExecutor() as ex:
        got = dict((t.key, v) for t, v in ex.run(tasks, progress=False))
    assert {k: v["text"] for k, v in got.items()} == {"t0": "x0", "t1": "x1", "t2": "x2"}
    assert all(v["pid"] != os.getpid() for v in got.values())  # they ran in worker processes ...
    for i in range(3):  # ... and the driver wrote their files where the tasks were told to write
        assert (tmp_path / f"o{i}" / "a.txt").read_text() == f"x{i}"
        assert (tmp_path / f"o{i}" / "sub" / "b.bin").read_bytes() == bytes(range(7))
    assert ray.is_initialized()  # a cluster it did not start is left running


def _fail(out_dirs):
    raise InputError("a bad input inside a task")


def test_a_task_error_reaches_the_driver_as_itself(ray_cluster, tmp_path):
    with pytest.raises(InputError, match="a bad input inside a task"):
        list(RayExecutor().run([Task("bad", _fail, (tmp_path / "o",))], progress=False))
    assert not (tmp_path / "o").exists()


def test_a_task_asking_for_more_cpus_than_the_cluster_has_is_refused(ray_cluster, tmp_path):
    with pytest.raises(InputError, match="needs 64 CPUs"):
        list(RayExecutor().run([Task("big", _write_pid, (tmp_path,), ("x",), num_cpus=64)], progress=False))


def test_a_tiny_real_ablation_gives_the_same_files_on_ray_and_locally(ray_cluster, tmp_path):
    train = make_tiny_split(tmp_path / "train", 2, 6, seed=1)
    val = make_tiny_split(tmp_path / "val", 1, 5, seed=2)
    cfg = AblationConfig(budget=Budget(steps=3), seed=0, repeats=2, model_overrides=TINY_MODEL,
                         train_overrides=TINY_TRAIN, threads=1, plots=False)
    variants = ablate.default_tracker_variants(buffers=(0,), thresholds=(0.3,))
    local = run_ablation(cfg, train, val, tmp_path / "local", progress=False, variants=variants)
    with RayExecutor() as ex:
        remote = run_ablation(cfg, train, val, tmp_path / "ray", progress=False, variants=variants, executor=ex)
    assert local.counts == remote.counts and remote.counts["trained"] == 6
    for name in ("runs.csv", "table.csv", "effects.csv", "tracker_table.csv"):
        assert (tmp_path / "ray" / name).read_bytes() == (tmp_path / "local" / name).read_bytes(), name
    # the detections themselves, not only the scores, are the same to the last bit
    for p in sorted((tmp_path / "local" / "detections").glob("*/*.dets.npz")):
        q = tmp_path / "ray" / p.relative_to(tmp_path / "local")
        with np.load(p) as a, np.load(q) as b:
            assert sorted(a.files) == sorted(b.files)
            for k in a.files:
                assert (a[k] == b[k]).all(), (p, k)
    # rerun on Ray: every stage is reused, nothing is submitted
    with RayExecutor() as ex:
        again = run_ablation(cfg, train, val, tmp_path / "ray", progress=False, variants=variants, executor=ex)
    assert again.counts["trained"] == again.counts["detected"] == again.counts["tracked"] == 0
    assert again.counts["reused_model"] == 6


class _KillsItsWorkerOnce(FakeStages):
    """The first attempt at training one model SIGKILLs its own worker process halfway through writing: the
    worker dies as it would from the OOM killer or a lost node."""

    def __init__(self, marker_dir: str, victim_seed: int):
        super().__init__()
        self.marker_dir, self.victim_seed = marker_dir, victim_seed

    def train(self, train_dir, run_dir, spec, budget, resume, progress):
        attempts = Path(self.marker_dir) / f"attempts-{spec.modules.model_label}-s{spec.seed}"
        with attempts.open("a") as fh:
            fh.write(f"{os.getpid()} resume={resume} last={(run_dir / 'last.pt').is_file()}\n")
        if spec.seed == self.victim_seed and spec.modules.m1 and not spec.modules.m2:
            if len(attempts.read_text().splitlines()) == 1:
                (run_dir / "last.pt").write_text("the killed attempt's checkpoint")
                os.kill(os.getpid(), signal.SIGKILL)
        return super().train(train_dir, run_dir, spec, budget, resume, progress)


def test_a_killed_worker_is_retried_and_nothing_is_lost_or_counted_twice(ray_cluster, tmp_path):
    train, val = _fake_split(tmp_path / "train"), _fake_split(tmp_path / "val")
    cfg = AblationConfig(budget=Budget(steps=5), seed=0, repeats=2, plots=False)
    marks = tmp_path / "marks"
    marks.mkdir()
    local = run_ablation(cfg, train, val, tmp_path / "local", stages=FakeStages(), progress=False,
                         variants=_fake_variants())
    with RayExecutor() as ex:
        remote = run_ablation(cfg, train, val, tmp_path / "ray", stages=_KillsItsWorkerOnce(str(marks), 1),
                              progress=False, variants=_fake_variants(), executor=ex)
    victim = (marks / "attempts-BM+M1-s1").read_text().splitlines()
    assert len(victim) == 2 and victim[0].split()[0] != victim[1].split()[0]  # killed, retried in a new process
    # the retry found the killed attempt's checkpoint in its node-local scratch folder and was asked to resume
    assert victim[0].split()[1:] == ["resume=False", "last=False"]
    assert victim[1].split()[1:] == ["resume=True", "last=True"]
    others = [p for p in marks.iterdir() if p.name != "attempts-BM+M1-s1"]
    assert len(others) == 5 and all(len(p.read_text().splitlines()) == 1 for p in others)
    assert remote.counts["trained"] == 6 and remote.counts == local.counts  # the retried model counted once
    pd.testing.assert_frame_equal(remote.runs.drop(columns=["model_dir", "detections_dir", "run_dir"]),
                                  local.runs.drop(columns=["model_dir", "detections_dir", "run_dir"]))
    assert (tmp_path / "ray" / "runs.csv").read_bytes() == (tmp_path / "local" / "runs.csv").read_bytes()
    (model_dir,) = (tmp_path / "ray" / "models").glob("BM+M1-s1-*")
    assert json.loads((model_dir / "stage.json").read_text())["status"] == "done"
    # the files of the attempt that succeeded, copied by the driver (the checkpoint it resumed from among them)
    assert (model_dir / "last.pt").read_text() == "the killed attempt's checkpoint"


def test_a_tiny_sweep_gives_the_same_table_on_ray_and_locally(ray_cluster, tmp_path):
    from mttjdt.studies.sweep import SweepConfig, run_sweep

    cfg = SweepConfig(factor="stride", levels=("1", "2"), seeds=1, sequences=1, frames=6, width=320, height=192,
                      base_overrides=("pixels_per_metre=7.0,11.0",), threads=1, plots=False)
    local = run_sweep(cfg, tmp_path / "local", progress=False)
    with RayExecutor() as ex:
        remote = run_sweep(cfg, tmp_path / "ray", progress=False, executor=ex)
    assert remote.counts == local.counts and remote.counts["synthesized"] == 2 and remote.counts["tracked"] == 6
    for name in ("sweep.csv", "summary.csv"):
        assert (tmp_path / "ray" / name).read_bytes() == (tmp_path / "local" / name).read_bytes(), name
    # the synthetic splits the workers made landed whole, and a rerun takes them as current
    with RayExecutor() as ex:
        again = run_sweep(dataclasses.replace(cfg), tmp_path / "ray", progress=False, executor=ex)
    assert again.counts["synthesized"] == again.counts["detected"] == again.counts["tracked"] == 0


@pytest.fixture(scope="module")
def ray_head():
    """A cluster as a user starts one (``ray start --head``, here on 127.0.0.1 with 2 CPUs): its address."""
    import socket
    import subprocess
    import time

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    temp = tempfile.mkdtemp(prefix="rayh", dir="/tmp")
    ray_bin = Path(sys.executable).parent / "ray"
    log = open(Path(temp) / "head.log", "w")
    head = subprocess.Popen([str(ray_bin), "start", "--head", "--block", "--node-ip-address=127.0.0.1",
                             f"--port={port}", "--num-cpus=2", "--include-dashboard=false", "--disable-usage-stats",
                             f"--temp-dir={temp}"], stdout=log, stderr=subprocess.STDOUT)
    deadline = time.monotonic() + 90
    open_since = None
    while True:  # ready: it says so, or its port has accepted connections for 5 s (another Ray's wording)
        assert head.poll() is None and time.monotonic() < deadline, (Path(temp) / "head.log").read_text()
        if "Ray runtime started" in (Path(temp) / "head.log").read_text():
            break
        with socket.socket() as probe:
            if probe.connect_ex(("127.0.0.1", port)) == 0:
                open_since = open_since or time.monotonic()
                if time.monotonic() - open_since > 5:
                    break
        time.sleep(0.5)
    yield f"127.0.0.1:{port}"
    head.terminate()  # --block: the head stops every process it started
    head.wait(timeout=60)
    log.close()


def test_the_cli_joins_a_running_cluster_and_writes_what_a_local_run_writes(ray_head, tmp_path):
    import subprocess

    train = make_tiny_split(tmp_path / "train", 2, 6, seed=1)
    val = make_tiny_split(tmp_path / "val", 1, 5, seed=2)
    sets = [a for o in TINY_MODEL for a in ("--set", f"model.{o}")] + \
           [a for o in TINY_TRAIN for a in ("--set", f"train.{o}")]
    common = ["ablate", "--train", str(train), "--val", str(val), "--budget", "3", "--repeats", "1", "--threads",
              "1", "--configs", "BM,BM+M1", "--no-tracker-ablation", "--no-progress", *sets]
    assert main(common + ["--out", str(tmp_path / "local")]) == 0
    env = {**os.environ, "RAY_ADDRESS": ""}
    done = subprocess.run([sys.executable, "-m", "mttjdt", *common, "--out", str(tmp_path / "ray"), "--executor",
                           "ray", "--ray-address", ray_head], capture_output=True, text=True, env=env, timeout=300)
    assert done.returncode == 0, done.stderr[-3000:]
    assert "trained 2 model(s)" in done.stdout
    for name in ("runs.csv", "table.csv", "effects.csv"):
        assert (tmp_path / "ray" / name).read_bytes() == (tmp_path / "local" / name).read_bytes(), name
