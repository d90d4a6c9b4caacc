"""The C-speed text layer: the C path and the validating path accept the same files and give the same arrays; the
vectorised writer prints what per-value formatting prints."""

from __future__ import annotations

import zlib

import numpy as np
import pytest

from mttjdt.data import textrows
from mttjdt.data.textrows import RowSpec, format_rows, read_rows
from mttjdt.errors import InputError


def _value_text(rng, v: float) -> str:
    """A number as people's files spell it: integers, fixed decimals, many digits, exponents, a leading +."""
    k = rng.integers(0, 6)
    if k == 0:
        return str(int(round(v)))
    if k == 1:
        return f"{v:.2f}"
    if k == 2:
        return repr(float(v))
    if k == 3:
        return f"{v:.6e}"
    if k == 4:
        return f"+{abs(v):.3f}"
    return f"{v:.4f}"


def _good_file(rng, kind: str, spec: RowSpec, n: int = 300) -> str:
    lines = []
    for i in range(n):
        count = int(rng.choice(spec.counts)) if kind in ("ragged", "trailing") else spec.max_columns
        vals = [str(int(rng.integers(1, 500))), str(int(rng.integers(-1, 90)))]
        vals += [_value_text(rng, rng.uniform(-50, 1900)), _value_text(rng, rng.uniform(-50, 1000))]
        vals += [_value_text(rng, rng.uniform(0.5, 80)), _value_text(rng, rng.uniform(0.5, 80))]
        vals += [_value_text(rng, rng.uniform(0, 1))]
        if spec.check_category:
            vals.append(str(int(rng.integers(0, 12))))
        while len(vals) < count:
            vals.append(_value_text(rng, rng.uniform(0.5, 90)))
        line = ",".join(vals[:count])
        if kind == "trailing":
            line += ","
        if kind == "spaces":
            line = "  " + line.replace(",", " , ") + " "
        lines.append(line)
        if kind == "blank" and i % 17 == 0:
            lines.append("" if i % 2 else "   ")
    eol = "\r\n" if kind == "crlf" else "\n"
    text = eol.join(lines)
    return text if kind == "no-final-newline" else text + eol


SPECS = {
    "annotation": RowSpec(10, 10),
    "result": RowSpec(8, 10),
    "mot": RowSpec(7, 10, check_category=False),
    "mttjdt": RowSpec(7, 12, allowed_columns=(7, 8, 12)),
}
KINDS = ("uniform", "ragged", "trailing", "blank", "crlf", "spaces", "no-final-newline")


@pytest.mark.parametrize("spec_name", list(SPECS))
@pytest.mark.parametrize("kind", KINDS)
def test_fast_and_validating_readers_agree_on_good_files(tmp_path, monkeypatch, spec_name, kind):
    spec = SPECS[spec_name]
    rng = np.random.default_rng(zlib.crc32(f"{spec_name}/{kind}".encode()))
    p = tmp_path / "f.txt"
    p.write_text(_good_file(rng, kind, spec), newline="")
    careful, careful_counts = textrows._parse_lines(p.read_text().splitlines(), p, spec)
    calls = []
    real = textrows._parse_lines
    monkeypatch.setattr(textrows, "_parse_lines", lambda *a: calls.append(1) or real(*a))
    fast, fast_counts = read_rows(p, spec, with_counts=True)
    if kind != "spaces":  # whitespace around fields is a doubt the C path may leave to the validating path
        assert calls == [], "a good file went through the validating path"
    np.testing.assert_array_equal(fast, careful)  # bit for bit, padding included
    np.testing.assert_array_equal(fast_counts, careful_counts)
    assert fast.shape == (careful.shape[0], spec.max_columns)


@pytest.mark.parametrize("defect, message", [
    ("1,5,nan,20,30,40,1,4,0,1", "expected finite numbers"),
    ("1,5,10,inf,30,40,1,4,0,1", "expected finite numbers"),
    ("1,5,10,20,x,40,1,4,0,1", "expected numbers, got 'x'"),
    ("1,5,,20,30,40,1,4,0,1", "expected numbers, got ''"),
    ("1,5,10,20,30,40,1,4,0", "expected 10 comma-separated columns, got 9"),
    ("0,5,10,20,30,40,1,4,0,1", "expected an integer frame number >= 1"),
    ("1,5,10,20,0,40,1,4,0,1", "expected width and height > 0"),
    ("1,5,10,20,30,-1,1,4,0,1", "expected width and height > 0"),
    ("1,5,10,20,30,40,1,4.5,0,1", "expected a category id 0..11"),
    ("\ufeff1,5,10,20,30,40,1,4,0,1", "expected numbers"),
])
@pytest.mark.parametrize("where", [1, 250])
def test_a_bad_line_anywhere_is_named_with_its_line(tmp_path, defect, message, where):
    good = "3,7,10.5,20.25,30,40,1,4,0,1"
    lines = [good] * 300
    lines[where - 1] = defect
    p = tmp_path / "a.txt"
    p.write_text("\n".join(lines) + "\n", encoding="utf-8")
    with pytest.raises(InputError) as exc:
        read_rows(p, SPECS["annotation"])
    assert str(exc.value).startswith(f"{p}:{where}: ") and message in str(exc.value)


def test_empty_and_blank_files_give_no_rows(tmp_path):
    for text in ("", "\n\n", "  \n"):
        p = tmp_path / "e.txt"
        p.write_text(text)
        rows, counts = read_rows(p, SPECS["result"], with_counts=True)
        assert rows.shape == (0, 10) and counts.shape == (0,)


@pytest.mark.parametrize("decimals", [0, 1, 2, 4])
def test_format_rows_prints_what_per_value_formatting_prints(decimals):
    rng = np.random.default_rng(decimals)
    n = 4000
    v = np.concatenate([rng.uniform(-3000, 3000, n), np.round(rng.uniform(-5, 5, n), decimals + 1),  # ties
                        -rng.uniform(0, 10.0 ** -decimals, 200), [0.0, -0.0, 1e9, -1e9, 0.5, 2.5]])
    ints = rng.integers(-10**12, 10**12, len(v))
    text = format_rows([ints, v], [0, decimals], tail=",-1").decode()
    want = "".join(f"{i},{np.round(x, decimals) + 0.0:.{decimals}f},-1\n" for i, x in zip(ints.tolist(), v.tolist()))
    assert text == want
    assert format_rows([np.zeros(0)], [2]) == b""
