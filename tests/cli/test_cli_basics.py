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
