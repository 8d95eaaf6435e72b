"""Figures quoted in the READMEs' prose, filled from (and checked against) the committed results.

A figure in hand-written text is written inline as::

    <!-- fig SOURCE FORMAT -->VALUE<!-- /fig -->

and rendered as just ``VALUE``. ``SOURCE`` names one value of a committed file under the results
root (``paths.results_root``):

- ``json:<file>:<key>/<key>/...``: a value of a JSON file, keys separated by ``/`` (keys may
  hold dots, e.g. ``json:paper/quoted.json:trials/dropped``; a space is written ``%20``, a list
  element by its index or by its fields, ``[mass_kg=1.3,angle_deg=0]``);
- ``json[min|max|sum|count|mean]:<file>:<keys>``: that aggregate over a list of numbers;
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

    def __init__(self, root: Path | str) -> None:
        self.root = Path(root)
        self._json: dict[str, Any] = {}
        self._csv: dict[str, pd.DataFrame] = {}

    def value(self, source: str) -> Any:
        """The value ``source`` names. Raises :class:`FigureError` saying what is missing."""
        kind, sep, rest = source.partition(":")
        m = re.fullmatch(r"(json|csv)(?:\[(\w+)\])?", kind)
        if not sep or m is None:
            raise FigureError(f"source '{source}': expected 'json…:…' or 'csv…:…'")
        aggregate = None
        if m[2] is not None:
            if m[2] not in AGGREGATES:
                raise FigureError(f"source '{source}': unknown aggregate '{m[2]}'")
            aggregate = AGGREGATES[m[2]]
        if m[1] == "json":
            file, sep, keys = rest.partition(":")
            if not sep or not keys:
                raise FigureError(f"source '{source}': expected json:<file>:<key>/<key>…")
            value = self._json_value(file, [unquote(k) for k in keys.split("/")], source)
            if aggregate is None:
                return value
            if not isinstance(value, list) or not value:
                raise FigureError(f"source '{source}': {file}:{keys} is not a non-empty list")
            return aggregate(pd.Series(value, dtype=float))
        parts = rest.split(":")
        if len(parts) != 3:
            raise FigureError(f"source '{source}': expected csv:<file>:<filters>:<column>")
        return self._csv_value(*parts, aggregate=aggregate, source=source)

    def _json_value(self, file: str, keys: list[str], source: str) -> Any:
        if file not in self._json:
            path = self.root / file
            if not path.is_file():
                raise FigureError(f"source '{source}': no file {path}")
            self._json[file] = json.loads(path.read_text(encoding="utf-8"))
        value = self._json[file]
        for i, key in enumerate(keys):
            if isinstance(value, list) and key.startswith("[") and key.endswith("]"):
                value = _select(value, key[1:-1], f"source '{source}': {file}")
            elif isinstance(value, list) and key.isdigit() and int(key) < len(value):
                value = value[int(key)]
            elif isinstance(value, dict) and key in value:
                value = value[key]
            else:
                raise FigureError(f"source '{source}': {file} has no key {'/'.join(keys[: i + 1])}")
        return value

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


def _select(items: list, filters: str, where: str) -> Any:
    """The one element of a list of objects whose fields equal ``filters`` (``a=1,b=x``)."""
    pairs = [item.partition("=") for item in filters.split(",") if item]
    if not pairs or any(not sep for _, sep, _ in pairs):
        raise FigureError(f"{where}: bad element filter '[{filters}]'")
    matches = [
        x
        for x in items
        if isinstance(x, dict) and all(k in x and _same(str(x[k]), unquote(v)) for k, _, v in pairs)
    ]
    if len(matches) != 1:
        raise FigureError(f"{where}: {len(matches)} elements match '[{filters}]', need one")
    return matches[0]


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
