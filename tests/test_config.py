"""Frozen-config helpers: dict round trip, file loading, --set overrides with type checks."""

import dataclasses
import json
from typing import Literal, Optional

import pytest

from mttjdt.config import apply_overrides, from_dict, load_config_file, to_dict
from mttjdt.errors import InputError


@dataclasses.dataclass(frozen=True)
class Inner:
    thresh: float = 0.5
    steps: tuple[int, ...] = (10, 20)


@dataclasses.dataclass(frozen=True)
class Outer:
    name: str = "x"
    buffer: int = 10
    flag: bool = False
    mode: Literal["a", "b"] = "a"
    limit: Optional[float] = None
    inner: Inner = Inner()

    def __post_init__(self):
        if self.buffer < 0:
            raise ValueError("buffer must be >= 0")


def test_round_trip():
    cfg = Outer(name="y", inner=Inner(thresh=0.7))
    assert from_dict(Outer, to_dict(cfg)) == cfg


def test_overrides_coerce_types_and_reach_nested():
    cfg = apply_overrides(Outer(), ["buffer=30", "flag=true", "mode=b", "inner.thresh=0.25", "inner.steps=1,2,3",
                                    "limit=none"])
    assert cfg == Outer(buffer=30, flag=True, mode="b", limit=None, inner=Inner(thresh=0.25, steps=(1, 2, 3)))
    assert apply_overrides(Outer(), {"limit": "2.5"}).limit == 2.5


@pytest.mark.parametrize(
    "override, message",
    [
        ("bufer=3", "unknown setting 'bufer'"),
        ("buffer=3.5", "expected an integer, got '3.5'"),
        ("flag=maybe", "expected true or false"),
        ("mode=c", r"expected one of \['a', 'b'\]"),
        ("noequals", "expected name=value"),
        ("buffer=-1", "buffer must be >= 0"),
        ("name.x=1", "has no sub-settings"),
    ],
)
def test_bad_overrides_are_clear(override, message):
    with pytest.raises(InputError, match=message):
        apply_overrides(Outer(), [override])


def test_load_json_and_toml(tmp_path):
    (tmp_path / "c.json").write_text(json.dumps({"buffer": 5, "inner": {"thresh": 0.1}}))
    assert load_config_file(Outer, tmp_path / "c.json") == Outer(buffer=5, inner=Inner(thresh=0.1))
    (tmp_path / "c.toml").write_text('name = "t"\n[inner]\nsteps = [1]\n')
    assert load_config_file(Outer, tmp_path / "c.toml") == Outer(name="t", inner=Inner(steps=(1,)))


def test_load_errors_name_the_file(tmp_path):
    bad = tmp_path / "bad.json"
    bad.write_text("{nope")
    with pytest.raises(InputError, match="bad.json: not a valid .json config"):
        load_config_file(Outer, bad)
    (tmp_path / "u.json").write_text('{"zzz": 1}')
    with pytest.raises(InputError, match=r"u.json: unknown setting\(s\) \['zzz'\]"):
        load_config_file(Outer, tmp_path / "u.json")
    with pytest.raises(InputError, match="cannot read config file"):
        load_config_file(Outer, tmp_path / "missing.json")
