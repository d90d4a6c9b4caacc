"""The CLI as a user meets it: help for every subcommand, one-line errors without tracebacks."""

import subprocess
import sys

import pytest

from mttjdt.cli import SUBCOMMANDS, build_parser, main


def run_cli(*args):
    return subprocess.run([sys.executable, "-m", "mttjdt", *args], capture_output=True, text=True)


def test_every_registered_subcommand_has_help():
    parser = build_parser()
    sub = next(a for a in parser._actions if a.dest == "command")
    # the product's commands, pinned here (not read from SUBCOMMANDS, which could be emptied): each registers,
    # and the list in mttjdt.cli is the same
    expected = ["demo", "synth", "characterize", "train", "track", "track-dets", "eval", "export", "view", "ablate",
                "analyze", "sweep", "report", "models", "bench"]
    assert list(sub.choices) == expected
    assert [c.replace("_", "-") for c in SUBCOMMANDS] == expected
    for name in sub.choices:
        with pytest.raises(SystemExit) as exc:
            main([name, "--help"])
        assert exc.value.code == 0


def test_no_command_prints_help_and_fails(capsys):
    assert main([]) == 2
    assert "usage: mttjdt" in capsys.readouterr().out


def test_version():
    out = run_cli("--version")
    assert out.returncode == 0 and out.stdout.startswith("mttjdt ")


def test_make_lab_binds_localhost_and_allows_root_only_as_root(tmp_path):
    """``make lab``: JupyterLab on 127.0.0.1; ``--allow-root`` exactly when running as root (JupyterLab refuses
    root without it and the project's machines run as root)."""
    import os
    import shutil
    from pathlib import Path

    if shutil.which("make") is None:
        pytest.fail("make is needed to run the README's commands")
    root = Path(__file__).resolve().parents[2]
    venv = tmp_path / "v"
    (venv / "bin").mkdir(parents=True)
    (venv / "bin" / ".installed").touch()  # the venv target is up to date: only the lab recipe is printed
    os.utime(venv / "bin" / ".installed", None)
    out = subprocess.run(["make", "-s", "-n", "-C", str(root), "lab", f"VENV={venv}"], capture_output=True,
                         text=True, check=True).stdout.strip().splitlines()[-1]
    assert out.startswith(f"{venv}/bin/jupyter lab notebooks/ --ip 127.0.0.1")
    flags = subprocess.run(["bash", "-c", out.replace(f"{venv}/bin/jupyter", "echo", 1)], capture_output=True,
                           text=True, check=True).stdout.split()
    assert flags[:4] == ["lab", "notebooks/", "--ip", "127.0.0.1"]
    assert ("--allow-root" in flags) == (os.geteuid() == 0)


def test_a_closed_pipe_is_a_quiet_exit():
    """``mttjdt models | head -1``: when the reader goes away the command stops without a traceback."""
    r = subprocess.run(f"{sys.executable} -m mttjdt models --help | head -1", shell=True, capture_output=True,
                       text=True)
    assert r.returncode == 0 and r.stdout.startswith("usage: mttjdt models")
    code = ("import sys, mttjdt.cli as c\n"
            "class Closed:\n"
            "    def write(self, s): raise BrokenPipeError(32, 'Broken pipe')\n"
            "    def flush(self): pass\n"
            "    def fileno(self): return sys.__stdout__.fileno()\n"
            "sys.stdout = Closed()\n"
            "sys.exit(c.main(['models']))\n")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert r.returncode == 141 and "Traceback" not in r.stderr, r.stderr


def test_one_convention_across_commands(tmp_path, capsys):
    """synth takes --out like every command that writes a folder (the positional still works); --no-progress is the
    one switch (--quiet, its old name, still accepted); track-dets takes track's tracker.NAME keys."""
    assert main(["synth", "--out", str(tmp_path / "a"), "--frames", "2", "--sequences", "1", "--size", "160x96",
                 "--no-progress"]) == 0
    assert (tmp_path / "a" / "annotations").is_dir()
    assert main(["synth", str(tmp_path / "b"), "--out", str(tmp_path / "c"), "--frames", "2"]) == 2
    assert "two output folders" in capsys.readouterr().err
    assert main(["synth", "--frames", "2"]) == 2
    assert "expected an output folder" in capsys.readouterr().err
    for name in ("synth", "characterize", "track", "sweep", "ablate", "train"):
        with pytest.raises(SystemExit):
            main([name, "--help"])
        assert "--no-progress" in capsys.readouterr().out, name
    dets = tmp_path / "d.txt"
    dets.write_text("\n".join(f"{t},-1,{10 + 2 * t},10,20,20,0.9" for t in range(1, 6)) + "\n")
    out = tmp_path / "o.txt"
    assert main(["track-dets", "--dets", str(dets), "--out", str(out), "--set", "tracker.track_buffer=5"]) == 0
    assert main(["track-dets", "--dets", str(dets), "--out", str(out), "--set", "track_buffer=5"]) == 0
    assert main(["track-dets", "--dets", str(dets), "--out", str(out), "--set", "post.score_thresh=0.2"]) == 2
    assert "runs no detector" in capsys.readouterr().err


def test_progress_bars_only_on_a_terminal(tmp_path):
    """Run with stderr piped (a log, CI): no progress bar is drawn although --no-progress was not given."""
    import subprocess
    import sys

    proc = subprocess.run([sys.executable, "-m", "mttjdt", "synth", str(tmp_path / "s"), "--frames", "3",
                           "--sequences", "1", "--size", "160x96"], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    assert "it/s" not in proc.stderr and "%|" not in proc.stderr
