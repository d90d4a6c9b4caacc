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
    assert set(sub.choices) <= {c.replace("_", "-") for c in SUBCOMMANDS} | set(SUBCOMMANDS)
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
