"""Strict readers (issue 20, class 4): YAML read as YAML 1.2 with duplicate keys refused, alias
bombs and oversized documents refused in well under a second, JSON without duplicates or NaN,
size caps checked before reading, strict decimal numbers."""

from __future__ import annotations

import math
import time

import numpy as np
import pytest
import yaml
from hypothesis import given, settings
from hypothesis import strategies as st

from gompst.config import REPO_ROOT
from gompst.inputfiles import (
    DEFAULT_MAX_BYTES,
    InputFileError,
    load_json_text,
    load_yaml_file,
    load_yaml_text,
    parse_decimal,
    read_text_file,
)

# (document, value under YAML 1.2, what PyYAML's YAML 1.1 safe_load makes of it)
YAML_1_1_SURPRISES = [
    ("v: 1:30", "1:30", 90),
    ("v: yes", "yes", True),
    ("v: no", "no", False),
    ("v: on", "on", True),
    ("v: off", "off", False),
    ("v: 010", 10, 8),
    ("v: 1e3", 1000.0, "1e3"),
    ("v: 1_000", "1_000", 1000),
    ("v: 2024-01-02", "2024-01-02", None),  # 1.1: a datetime.date
    ("v: 0b101", "0b101", 5),
    ("v: +.5", 0.5, "+.5"),
    ("v: .inf", math.inf, math.inf),
    ("v: ~", None, None),
    ("v: True", True, True),
]


@pytest.mark.parametrize(("doc", "v12", "v11"), YAML_1_1_SURPRISES)
def test_yaml_is_read_as_yaml_1_2(doc, v12, v11):
    assert load_yaml_text(doc) == {"v": v12}
    if v11 is not None:
        assert yaml.safe_load(doc) == {"v": v11}


def test_committed_configuration_reads_the_same():
    """Every committed YAML file means the same under the strict reader (no file relied on a
    YAML 1.1 reading), apart from exponents without a dot that YAML 1.1 left as strings."""
    for path in [REPO_ROOT / "params.yaml", *sorted((REPO_ROOT / "conf").rglob("*.yaml"))]:
        old = yaml.safe_load(path.read_text())
        new = load_yaml_file(path)
        _same(old, new, str(path))


def _same(old, new, where):
    if isinstance(old, dict):
        assert set(old) == set(new), where
        for k in old:
            _same(old[k], new[k], f"{where}.{k}")
    elif isinstance(old, list):
        assert len(old) == len(new), where
        for i, (a, b) in enumerate(zip(old, new, strict=True)):
            _same(a, b, f"{where}[{i}]")
    elif isinstance(old, str) and isinstance(new, float):
        assert float(old) == new, where  # '1.0e5' (1.1: a string) is the float 1e5
    else:
        assert old == new, where


def _nested(rng: np.random.Generator, depth: int) -> dict:
    return {
        f"k{i}": _nested(rng, depth - 1) if depth and rng.random() < 0.5 else float(rng.random())
        for i in range(int(rng.integers(1, 4)))
    }


def _mappings(tree, prefix=()):
    yield prefix
    for k, v in tree.items():
        if isinstance(v, dict):
            yield from _mappings(v, (*prefix, k))


def _emit(tree, dup_at, dup_key, prefix=(), indent=""):
    """Block YAML of ``tree``; the mapping at ``dup_at`` gets ``dup_key`` a second time."""
    lines = []
    for k, v in tree.items():
        if isinstance(v, dict):
            lines.append(f"{indent}{k}:")
            lines += _emit(v, dup_at, dup_key, (*prefix, k), indent + "  ")
        else:
            lines.append(f"{indent}{k}: {v!r}")
    if prefix == dup_at:
        lines.append(f"{indent}{dup_key}: 1.0")
    return lines


@pytest.mark.parametrize("seed", range(10))
def test_duplicate_keys_at_any_depth_are_an_error(seed):
    rng = np.random.default_rng([40, seed])
    tree = _nested(rng, 4)
    assert load_yaml_text(yaml.safe_dump(tree)) == tree
    mappings = list(_mappings(tree))
    where = mappings[int(rng.integers(len(mappings)))]
    target = tree
    for k in where:
        target = target[k]
    key = str(rng.choice(sorted(target)))
    text = "\n".join(_emit(tree, where, key)) + "\n"
    with pytest.raises(InputFileError, match=f"duplicate key '{key}'"):
        load_yaml_text(text)


def _alias_bomb(levels: int, fan: int) -> str:
    lines = [f"l0: &l0 [{', '.join(['lol'] * fan)}]"]
    for i in range(1, levels):
        lines.append(f"l{i}: &l{i} [{', '.join([f'*l{i - 1}'] * fan)}]")
    return "\n".join(lines) + "\n"


@pytest.mark.parametrize(("levels", "fan"), [(9, 9), (20, 4), (6, 30)])
def test_alias_bomb_is_refused_quickly(levels, fan):
    start = time.perf_counter()
    with pytest.raises(InputFileError, match="alias"):
        load_yaml_text(_alias_bomb(levels, fan))
    assert time.perf_counter() - start < 0.5


def test_recursive_alias_is_refused():
    with pytest.raises(InputFileError, match="recursive alias"):
        load_yaml_text("a: &a [1, *a]\n")


@pytest.mark.parametrize("form", ["flow", "block"])
def test_an_oversized_list_is_refused_in_well_under_a_second(tmp_path, form):
    n = 1_500_000  # ~3-4 MB: under the byte cap, so the value count must stop it
    text = ("v: [" + ", ".join(["1"] * n) + "]\n") if form == "flow" else "v:\n" + "- 1\n" * n
    path = tmp_path / "big.yaml"
    path.write_text(text[: DEFAULT_MAX_BYTES - 10] if len(text) > DEFAULT_MAX_BYTES else text)
    start = time.perf_counter()
    with pytest.raises(InputFileError, match="too large"):
        load_yaml_file(path)
    assert time.perf_counter() - start < 0.5


def test_a_50_mb_file_is_refused_before_reading(tmp_path):
    path = tmp_path / "huge.yaml"
    with path.open("wb") as fh:
        fh.truncate(50 * 1024 * 1024)
    start = time.perf_counter()
    with pytest.raises(InputFileError, match="cap"):
        load_yaml_file(path)
    assert time.perf_counter() - start < 0.1


def test_deep_nesting_is_an_error_not_a_recursion_error():
    for text in ("[" * 50_000, "a:\n" + "".join("  " * i + f"k{i}:\n" for i in range(1, 3000))):
        with pytest.raises(InputFileError):
            load_yaml_text(text)
    with pytest.raises(InputFileError, match="nested too deeply"):
        load_json_text("[" * 100_000 + "]" * 100_000)


@pytest.mark.parametrize("seed", range(6))
def test_json_duplicate_keys_and_nan(seed):
    rng = np.random.default_rng([41, seed])
    keys = [f"k{i}" for i in range(int(rng.integers(2, 8)))]
    dup = str(rng.choice(keys))
    body = ", ".join(f'"{k}": {i}' for i, k in enumerate([*keys, dup]))
    with pytest.raises(InputFileError, match="duplicate key"):
        load_json_text("{" + body + "}")
    for constant in ("NaN", "Infinity", "-Infinity"):
        with pytest.raises(InputFileError, match="NaN/Infinity"):
            load_json_text(f'{{"a": {constant}}}')
    # Where the caller allows them, the constants come through as floats.
    assert math.isnan(load_json_text('{"a": NaN}', allow_nan=True)["a"])
    assert load_json_text('{"a": -Infinity}', allow_nan=True)["a"] == -math.inf


def test_text_files(tmp_path):
    path = tmp_path / "f.yaml"
    path.write_bytes(b"\xef\xbb\xbfa: 1\n")
    assert read_text_file(path) == "a: 1\n"
    path.write_bytes(b"a: 1\n\x00\x00")
    with pytest.raises(InputFileError, match="binary content"):
        read_text_file(path)
    path.write_bytes("a: é\n".encode("latin-1"))
    with pytest.raises(InputFileError, match="not UTF-8"):
        read_text_file(path)
    with pytest.raises(InputFileError, match="directory"):
        read_text_file(tmp_path)


# ------------------------------------------------------------------------------ decimals
@settings(max_examples=300, derandomize=True, deadline=None)
@given(st.floats(allow_nan=False, allow_infinity=False))
def test_every_float_spelling_a_recorder_writes_parses_exactly(x):
    for text in (repr(x), f"{x:e}", f"{x:.17g}", f"{x:.17E}"):
        assert parse_decimal(text) == float(text)


@settings(max_examples=300, derandomize=True, deadline=None)
@given(st.integers(min_value=0, max_value=10**9), st.integers(min_value=1, max_value=8))
def test_underscores_and_non_ascii_digits_are_refused(n, pos):
    text = str(n)
    if len(text) > 1:
        cut = min(pos, len(text) - 1)
        with pytest.raises(ValueError, match="not a decimal number"):
            parse_decimal(text[:cut] + "_" + text[cut:])
    for zero in (0x0660, 0x06F0, 0x0966, 0xFF10):
        with pytest.raises(ValueError, match="not a decimal number"):
            parse_decimal("".join(chr(zero + int(c)) for c in text))
