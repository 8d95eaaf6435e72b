"""Figures quoted in the READMEs' prose, filled from (and checked against) the committed results.

A figure in hand-written text is written inline as::

    <!-- fig SOURCE FORMAT -->VALUE<!-- /fig -->

and rendered as just ``VALUE``. ``SOURCE`` names one value of a committed file under the results
root (``paths.results_root``):

- ``json:<file>:<key>/<key>/...``: a value of a JSON file, keys separated by ``/`` (keys may
  hold dots, e.g. ``json:paper/quoted.json:trials/dropped``; a space is written ``%20``, a list
  element by its index or by its fields, ``[mass_kg=1.3,angle_deg=0]``);
- ``json[min|max|sum|count|mean]:<file>:<keys>``: that aggregate over a list of numbers;
- a key ``*`` takes every element of a list (every value of an object) and ``[*<filters>]``
  every element whose fields pass the filters, the keys after it applying to each: the source
  is then a list, for an aggregate only (nested lists are flattened; ``None`` is skipped and
  not counted; ``count`` counts elements of any kind, ``sum`` of booleans counts the true ones:
  ``json[count]:paper/cell/calibration.json:property_4_pressure_lead/runs/[*angle_deg=0]``).
  An element filter is ``field=value`` or, for a number, ``field<value`` (``<=``, ``>``,
  ``>=``): ``[*angle_deg=90,manifold_lead_ms>=30]``;
- ``yaml:<file>:<keys>`` (and ``yaml[…]``): a value of a YAML file *of the repository* (the
  parent of the results root unless :class:`ResultFiles` is told otherwise), with the keys of
  ``json:``; for the parameters a README quotes, ``yaml:params.yaml:cells/paper/cup/…``;
- ``csv:<file>:<col>=<value>,...:<column>``: ``column`` of the one row of a CSV file whose
  columns equal the values (numbers compared as numbers, an empty value matches an empty cell,
  a space is written ``%20``);
- ``csv[min|max|sum|count|mean]:<file>:<filters>:<column>``: that aggregate over every matching
  row (the filters may be empty: ``csv[max]:regime_map.csv::static_vacuum_kpa``).

``FORMAT`` is a Python format spec for the value (``.3f``, ``d``, ``,d``); a leading ``%``
multiplies by 100 first (``%.1f`` writes a rate of 0.133 as ``13.3``), a leading ``x<factor>:``
by the factor (``x1000:.1f`` writes 0.0061 s as ``6.1`` ms). :func:`fill_figures`
rewrites every ``VALUE`` from the files; :func:`stale_figures` lists those that differ, which is
what the tests check so that a README cannot drift from its results.
"""

from __future__ import annotations

import json
import math
import re
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any
from urllib.parse import unquote

import pandas as pd

MARKER = re.compile(r"<!-- fig (?P<source>\S+) (?P<format>\S+) -->(?P<value>.*?)<!-- /fig -->")
AGGREGATES: dict[str, Callable[[pd.Series], Any]] = {
    "min": lambda s: s.min(),
    "max": lambda s: s.max(),
    "sum": lambda s: s.sum(),
    "mean": lambda s: s.mean(),
    "count": lambda s: int(s.count()),
}


class FigureError(ValueError):
    """A quoted figure's source cannot be read: the message names the README line and source."""


@dataclass(frozen=True)
class QuotedFigure:
    """One inline figure of a text: its 1-based ``line``, ``source``, ``format`` and the
    ``written`` value between the markers."""

    line: int
    source: str
    format: str
    written: str


def quoted_figures(text: str) -> list[QuotedFigure]:
    """Every inline figure of ``text``, in order."""
    out = []
    for number, line in enumerate(text.splitlines(), start=1):
        for m in MARKER.finditer(line):
            out.append(QuotedFigure(number, m["source"], m["format"], m["value"]))
    return out


class ResultFiles:
    """Reads sources below ``root`` (the results root), each file once."""

    def __init__(self, root: Path | str, repo_root: Path | str | None = None) -> None:
        self.root = Path(root)
        self.repo_root = self.root.parent if repo_root is None else Path(repo_root)
        self._json: dict[str, Any] = {}
        self._csv: dict[str, pd.DataFrame] = {}

    def value(self, source: str) -> Any:
        """The value ``source`` names. Raises :class:`FigureError` saying what is missing."""
        kind, sep, rest = source.partition(":")
        m = re.fullmatch(r"(json|yaml|csv)(?:\[(\w+)\])?", kind)
        if not sep or m is None:
            raise FigureError(f"source '{source}': expected 'json…:…', 'yaml…:…' or 'csv…:…'")
        aggregate = None
        if m[2] is not None:
            if m[2] not in AGGREGATES:
                raise FigureError(f"source '{source}': unknown aggregate '{m[2]}'")
            aggregate = AGGREGATES[m[2]]
        if m[1] in ("json", "yaml"):
            file, sep, keys = rest.partition(":")
            if not sep or not keys:
                raise FigureError(f"source '{source}': expected {m[1]}:<file>:<key>/<key>…")
            parts = [unquote(k) for k in keys.split("/")]
            value, many = self._tree_value(m[1], file, parts, source)
            if aggregate is None:
                if many:
                    raise FigureError(f"source '{source}': '*' gives a list, name an aggregate")
                return value
            if not isinstance(value, list) or (not value and m[2] != "count"):
                raise FigureError(f"source '{source}': {file}:{keys} is not a non-empty list")
            return _aggregate(m[2], value, source)
        parts = rest.split(":")
        if len(parts) != 3:
            raise FigureError(f"source '{source}': expected csv:<file>:<filters>:<column>")
        return self._csv_value(*parts, aggregate=aggregate, source=source)

    def _tree_value(self, kind: str, file: str, keys: list[str], source: str) -> tuple[Any, bool]:
        """The value at ``keys`` of a JSON (results root) or YAML (repository) file, and whether
        a ``*`` key made it a list of values."""
        cache = f"{kind}:{file}"
        if cache not in self._json:
            path = (self.root if kind == "json" else self.repo_root) / file
            if not path.is_file():
                raise FigureError(f"source '{source}': no file {path}")
            if kind == "json":
                self._json[cache] = json.loads(path.read_text(encoding="utf-8"))
            else:
                from gompst.inputfiles import InputFileError, load_yaml_file

                try:
                    self._json[cache] = load_yaml_file(path)
                except InputFileError as exc:
                    raise FigureError(f"source '{source}': {exc}") from None
        where = f"source '{source}': {file}"
        many = any(k == "*" or k.startswith("[*") for k in keys)
        return _walk(self._json[cache], keys, 0, where, keys), many

    def _csv_value(self, file: str, filters: str, column: str, *, aggregate, source: str) -> Any:
        if file not in self._csv:
            path = self.root / file
            if not path.is_file():
                raise FigureError(f"source '{source}': no file {path}")
            self._csv[file] = pd.read_csv(path, dtype=str, keep_default_na=False)
        df = self._csv[file]
        if column not in df.columns:
            raise FigureError(f"source '{source}': {file} has no column '{column}'")
        rows = df
        for item in filter(None, filters.split(",")):
            name, sep, wanted = item.partition("=")
            if not sep or name not in df.columns:
                raise FigureError(f"source '{source}': bad filter '{item}' for {file}")
            wanted = unquote(wanted)
            rows = rows[rows[name].map(lambda cell, w=wanted: _same(cell, w)).astype(bool)]
        values = rows[column]
        if aggregate is AGGREGATES["count"]:
            return len(values)  # counts rows, whatever the column holds
        if aggregate is not None:
            if values.empty:
                raise FigureError(f"source '{source}': no row of {file} matches '{filters}'")
            return aggregate(pd.to_numeric(values, errors="raise"))
        if len(values) != 1:
            raise FigureError(
                f"source '{source}': {len(values)} rows of {file} match '{filters}', need one"
            )
        return _number(values.iloc[0])


def _walk(value: Any, keys: list[str], i: int, where: str, all_keys: list[str]) -> Any:
    """``value`` at ``keys[i:]``; a ``*`` or ``[*…]`` key maps the rest over the elements."""
    for j in range(i, len(keys)):
        key = keys[j]
        if key == "*" and isinstance(value, list | dict):
            items = value if isinstance(value, list) else list(value.values())
            return [_walk(x, keys, j + 1, where, all_keys) for x in items]
        if key.startswith("[*") and key.endswith("]") and isinstance(value, list):
            chosen = _matching(value, key[2:-1], where) if key != "[*]" else value
            return [_walk(x, keys, j + 1, where, all_keys) for x in chosen]
        if isinstance(value, list) and key.startswith("[") and key.endswith("]"):
            value = _select(value, key[1:-1], where)
        elif isinstance(value, list) and key.isdigit() and int(key) < len(value):
            value = value[int(key)]
        elif isinstance(value, dict) and key in value:
            value = value[key]
        else:
            raise FigureError(f"{where} has no key {'/'.join(all_keys[: j + 1])}")
    return value


FILTER = re.compile(r"(?P<field>[^<>=]+)(?P<op><=|>=|<|>|=)(?P<value>.*)")
ORDER: dict[str, Callable[[float, float], bool]] = {
    "<": lambda a, b: a < b,
    "<=": lambda a, b: a <= b,
    ">": lambda a, b: a > b,
    ">=": lambda a, b: a >= b,
}


def _passes(x: Any, field: str, op: str, wanted: str) -> bool:
    if not isinstance(x, dict) or field not in x:
        return False
    if op == "=":
        return _same(str(x[field]), wanted)
    v = x[field]
    if isinstance(v, bool) or not isinstance(v, int | float):
        return False  # None (no value) passes no comparison
    return ORDER[op](float(v), float(wanted))


def _matching(items: list, filters: str, where: str) -> list:
    """The elements of a list of objects whose fields pass ``filters`` (``a=1,b>=2``)."""
    parsed = [FILTER.fullmatch(item) for item in filters.split(",") if item]
    if not parsed or any(p is None for p in parsed):
        raise FigureError(f"{where}: bad element filter '[{filters}]'")
    for p in parsed:
        if p["op"] != "=":
            try:
                float(p["value"])
            except ValueError:
                raise FigureError(f"{where}: bad element filter '[{filters}]'") from None
    return [
        x
        for x in items
        if all(_passes(x, p["field"], p["op"], unquote(p["value"])) for p in parsed)
    ]


def _select(items: list, filters: str, where: str) -> Any:
    """The one element of a list of objects whose fields pass ``filters`` (``a=1,b=x``)."""
    matches = _matching(items, filters, where)
    if len(matches) != 1:
        raise FigureError(f"{where}: {len(matches)} elements match '[{filters}]', need one")
    return matches[0]


def _flatten(value: Any) -> list:
    if isinstance(value, list):
        return [y for x in value for y in _flatten(x)]
    return [value]


def _aggregate(name: str, value: list, source: str) -> Any:
    """Aggregate ``name`` over the (flattened) list ``value``, ``None`` skipped."""
    items = [x for x in _flatten(value) if x is not None]
    if name == "count":
        return len(items)
    if any(isinstance(x, str | dict) for x in items) or not items:
        raise FigureError(f"source '{source}': '{name}' needs numbers, got {items[:3]!r}")
    return AGGREGATES[name](pd.Series([float(x) for x in items], dtype=float))


def _number(cell: str) -> Any:
    try:
        value = float(cell)
    except ValueError:
        return cell
    return int(value) if value.is_integer() and "." not in cell and "e" not in cell else value


def _same(cell: str, wanted: str) -> bool:
    if cell == wanted:
        return True
    try:
        return math.isclose(float(cell), float(wanted), rel_tol=1e-9, abs_tol=1e-12)
    except ValueError:
        return False


def format_value(value: Any, spec: str) -> str:
    """``value`` formatted by the marker's ``spec`` (a leading ``%`` multiplies by 100)."""
    if value is None or (isinstance(value, float) and not math.isfinite(value)):
        return "n/a"
    if spec.startswith("%"):
        return format(100.0 * float(value), spec[1:])
    if spec.startswith("x") and ":" in spec:
        factor, _, rest = spec[1:].partition(":")
        return format(float(factor) * float(value), rest)
    return format(value, spec)


def _render(m: re.Match, files: ResultFiles, where: str) -> str:
    try:
        value = format_value(files.value(m["source"]), m["format"])
    except FigureError as exc:
        raise FigureError(f"{where}: {exc}") from None
    except (TypeError, ValueError) as exc:
        raise FigureError(
            f"{where}: source '{m['source']}' format '{m['format']}': {exc}"
        ) from None
    return f"<!-- fig {m['source']} {m['format']} -->{value}<!-- /fig -->"


def fill_figures(text: str, files: ResultFiles, name: str = "README") -> str:
    """``text`` with every inline figure's value rewritten from ``files``. Raises
    :class:`FigureError` naming ``name``, the line and the source of the first bad figure."""
    lines = text.split("\n")
    for i, line in enumerate(lines):
        lines[i] = MARKER.sub(lambda m, n=i: _render(m, files, f"{name}:{n + 1}"), line)
    return "\n".join(lines)


def stale_figures(text: str, files: ResultFiles, name: str = "README") -> list[str]:
    """One message per inline figure of ``text`` whose written value is not what its source
    gives now (empty: the text is up to date)."""
    out = []
    for fig in quoted_figures(text):
        try:
            expected = format_value(files.value(fig.source), fig.format)
        except FigureError as exc:
            out.append(f"{name}:{fig.line}: {exc}")
            continue
        if fig.written != expected:
            out.append(
                f"{name}:{fig.line}: {fig.source} reads {fig.written!r}, the results give "
                f"{expected!r}"
            )
    return out
