"""Every command that writes checks its output paths first: a file where a folder is expected (or the other way
round), or a path that cannot be created, is one ``error:`` line and exit 2, before any work and with nothing
written."""

from __future__ import annotations

import pytest

from mttjdt.cli import main
from mttjdt.errors import InputError
from mttjdt.fileio import check_writable


@pytest.fixture()
def a_file(tmp_path):
    f = tmp_path / "existing.txt"
    f.write_text("keep me\n")
    return f


def _commands(a_file, tmp_path):
    d = tmp_path / "a_dir"
    d.mkdir(exist_ok=True)
    below_file = a_file / "sub" / "out"  # a path under a file can never be created
    missing = tmp_path / "missing"
    return {
        "track": ["track", "--data", str(missing), "--out", str(a_file)],
        "track --rrd": ["track", "--data", str(missing), "--out", str(tmp_path / "r"), "--rrd", str(d)],
        "demo": ["demo", "--out", str(a_file)],
        "train": ["train", "--data", str(missing), "--out", str(a_file)],
        "export": ["export", "--weights", str(missing), "--out", str(a_file)],
        "ablate": ["ablate", "--data", str(missing), "--out", str(a_file)],
        "analyze": ["analyze", "--data", str(missing), "--pred", str(missing), "--out", str(below_file)],
        "synth": ["synth", str(a_file), "--preset", "tiny"],
        "eval --json": ["eval", "--gt", str(missing), "--pred", str(missing), "--json", str(d)],
        "eval --csv": ["eval", "--gt", str(missing), "--pred", str(missing), "--csv", str(below_file)],
        "characterize --csv": ["characterize", str(missing), "--csv", str(d)],
        "view --rrd": ["view", "--data", str(missing), "--pred", str(missing), "--rrd", str(d)],
        "bench model --csv": ["bench", "model", "--csv", str(d)],
        "bench tracker --csv": ["bench", "tracker", "--csv", str(d)],
        "bench layers --csv": ["bench", "layers", "--csv", str(d)],
    }


@pytest.mark.parametrize("name", ["track", "track --rrd", "demo", "train", "export", "ablate", "analyze", "synth",
                                  "eval --json", "eval --csv", "characterize --csv", "view --rrd",
                                  "bench model --csv", "bench tracker --csv", "bench layers --csv"])
def test_an_unwritable_output_is_one_line_and_exit_2(name, a_file, tmp_path, capsys):
    argv = _commands(a_file, tmp_path)[name]
    before = sorted(p.name for p in tmp_path.iterdir())
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error: ") and "Traceback" not in err[0], err
    assert any(k in err[0] for k in ("expected a folder", "expected a file", "cannot create")), err[0]
    assert a_file.read_text() == "keep me\n"  # nothing replaced
    assert sorted(p.name for p in tmp_path.iterdir()) == before  # nothing created


def test_track_dets_out_below_a_file(a_file, tmp_path, capsys):
    dets = tmp_path / "dets.txt"
    dets.write_text("1,-1,10,10,5,5,0.9,-1,-1,-1\n")
    assert main(["track-dets", "--dets", str(dets), "--out", str(a_file / "r.txt")]) == 2
    assert "cannot create" in capsys.readouterr().err


def test_check_writable_cases(tmp_path, a_file):
    assert check_writable(tmp_path / "new" / "deeper", "dir") == tmp_path / "new" / "deeper"
    assert not (tmp_path / "new").exists()  # creates nothing
    assert check_writable(tmp_path, "dir") == tmp_path
    assert check_writable(a_file, "file") == a_file  # an existing file is replaced atomically later
    with pytest.raises(InputError, match="expected a folder to write into, but a file is there"):
        check_writable(a_file, "dir")
    with pytest.raises(InputError, match="expected a file to write, but a folder is there"):
        check_writable(tmp_path, "file")
    with pytest.raises(InputError, match="is a file, not a folder"):
        check_writable(a_file / "x.csv", "file", what="--csv")
    with pytest.raises(InputError, match="empty"):
        check_writable("", "dir")
    with pytest.raises(ValueError):
        check_writable(tmp_path, "socket")


def test_check_writable_unwritable_folder(tmp_path, monkeypatch):
    """A folder the process may not write (root may write anywhere, so the permission answer is faked)."""
    import mttjdt.fileio as fileio

    monkeypatch.setattr(fileio.os, "access", lambda path, mode: False)
    with pytest.raises(InputError, match="cannot create it: .* is not writable"):
        check_writable(tmp_path / "out", "dir")
    with pytest.raises(InputError, match="permission denied"):
        check_writable(tmp_path, "dir")
