"""Strict readers for the files a user hands to gompst (problem files, params, model cards, raw-log
metadata): every one goes through here so that a bad file is refused with a message naming the
file and what is wrong, quickly and without reading unbounded data.

- **Size caps** are checked with ``stat`` before a byte is read, and only regular files are read
  (a FIFO or ``/dev/zero`` would block or never end).
- **Text** must be UTF-8; a UTF-8 byte-order mark is stripped (spreadsheet exports write one); a
  NUL byte means binary content and says so.
- **YAML** is read with the YAML 1.2 core schema instead of PyYAML's YAML 1.1 one: ``yes``/``no``/
  ``on``/``off`` stay strings, ``1:30`` is a string (not sexagesimal 90), ``010`` is ten (not
  octal), ``1e3`` is a float, there are no implicit timestamps and no ``<<`` merge keys.
  ``.inf``/``.nan`` are floats as in YAML 1.2; the callers' validators reject them wherever a
  finite number is required. Duplicate mapping keys are an error (PyYAML keeps the last one
  silently). The composed node graph is measured with aliases expanded before anything is built
  from it, so an alias bomb ("billion laughs") or a recursive alias is refused at once.
- **JSON**: duplicate keys and the non-standard constants ``NaN``/``Infinity`` are errors; nesting
  deeper than Python's recursion limit is an error, not a ``RecursionError`` traceback.

PyYAML and the standard ``json`` module do the parsing; only their resolvers and hooks are set
here (there is no maintained YAML 1.2 loader among the project's dependencies: ruamel.yaml would
be one more, and its duplicate-key and alias-size handling would still need the same checks).
"""

from __future__ import annotations

import json
import math
import re
import stat
from pathlib import Path
from typing import Any, ClassVar

import yaml

__all__ = [
    "DECIMAL_PATTERN",
    "DEFAULT_MAX_BYTES",
    "DEFAULT_MAX_NODES",
    "InputFileError",
    "check_finite_tree",
    "load_json_file",
    "load_json_text",
    "load_yaml_file",
    "load_yaml_text",
    "parse_decimal",
    "read_bytes_capped",
    "read_text_file",
]

#: Size cap of a configuration-like input (problem, params, model card, meta.json) [bytes]. The
#: committed ones are 1–20 kB; 4 MiB leaves room for long notes and metadata.
DEFAULT_MAX_BYTES = 4 * 1024 * 1024
#: Nodes of a YAML document counted with every alias expanded (the paper's params.yaml: ~800;
#: parsing 20 000 takes ~0.2 s with libyaml).
DEFAULT_MAX_NODES = 20_000

UTF8_BOM = b"\xef\xbb\xbf"

#: An ASCII decimal number as people and recorders write it: ``-1``, ``0.5``, ``.5``, ``1e-3``,
#: ``nan``/``inf`` (case-insensitive; callers reject them where a finite value is needed).
#: Python's ``float()`` also takes ``0_5``, ``1_000`` and non-ASCII digits (``١٢``); none of them
#: is a number any recorder writes, so each is refused rather than silently read.
DECIMAL_PATTERN = re.compile(
    r"[+-]?(?:(?:[0-9]+(?:\.[0-9]*)?|\.[0-9]+)(?:[eE][+-]?[0-9]+)?|inf|infinity|nan)",
    re.IGNORECASE,
)


class InputFileError(ValueError):
    """An input file cannot be read as what it should be. ``path``, ``field`` (``"-"`` for the
    file as a whole) and ``reason`` name the problem; the message is ``path: field: reason``."""

    def __init__(self, path: Path | str, reason: str, field: str = "-") -> None:
        self.path = str(path)
        self.field = field
        self.reason = reason
        super().__init__(f"{path}: {reason}" if field == "-" else f"{path}: {field}: {reason}")


def parse_decimal(text: str) -> float:
    """``float(text)`` for a :data:`DECIMAL_PATTERN` number (surrounding blanks allowed); raises
    ``ValueError`` for anything else."""
    stripped = text.strip()
    if not DECIMAL_PATTERN.fullmatch(stripped):
        raise ValueError(f"not a decimal number: {text!r}")
    return float(stripped)


def read_bytes_capped(path: Path | str, max_bytes: int = DEFAULT_MAX_BYTES) -> bytes:
    """The bytes of the regular file ``path``; raises :class:`InputFileError` if it is missing, not
    a regular file, or larger than ``max_bytes`` (checked before reading)."""
    path = Path(path)
    try:
        st = path.stat()
    except FileNotFoundError:
        raise InputFileError(path, "file not found") from None
    except OSError as exc:
        raise InputFileError(path, f"cannot be read ({exc.strerror or exc})") from None
    if stat.S_ISDIR(st.st_mode):
        raise InputFileError(path, "is a directory, not a file")
    if not stat.S_ISREG(st.st_mode):
        raise InputFileError(path, "is not a regular file (a device, pipe or socket)")
    if st.st_size > max_bytes:
        raise InputFileError(
            path, f"file is {st.st_size} bytes, larger than the {max_bytes}-byte cap for this input"
        )
    try:
        with path.open("rb") as fh:
            data = fh.read(max_bytes + 1)
    except OSError as exc:
        raise InputFileError(path, f"cannot be read ({exc.strerror or exc})") from None
    if len(data) > max_bytes:  # grew between stat and read
        raise InputFileError(path, f"file is larger than the {max_bytes}-byte cap for this input")
    return data


def decode_text(data: bytes, path: Path | str) -> str:
    """UTF-8 text of ``data`` without a leading byte-order mark; NUL bytes mean binary content."""
    if data.startswith(UTF8_BOM):
        data = data[len(UTF8_BOM) :]
    nul = data.find(b"\x00")
    if nul >= 0:
        raise InputFileError(path, f"binary content (NUL byte at offset {nul}), expected text")
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise InputFileError(
            path, f"not UTF-8 text (byte 0x{data[exc.start]:02x} at offset {exc.start})"
        ) from None


def read_text_file(path: Path | str, max_bytes: int = DEFAULT_MAX_BYTES) -> str:
    """:func:`read_bytes_capped` then :func:`decode_text`."""
    return decode_text(read_bytes_capped(path, max_bytes), path)


# ---------------------------------------------------------------------------------------- YAML
_YAML12_RESOLVERS: tuple[tuple[str, re.Pattern[str], list[str]], ...] = (
    ("tag:yaml.org,2002:bool", re.compile(r"^(?:true|True|TRUE|false|False|FALSE)$"), list("tTfF")),
    (
        "tag:yaml.org,2002:int",
        re.compile(r"^(?:[-+]?[0-9]+|0o[0-7]+|0x[0-9a-fA-F]+)$"),
        list("-+0123456789"),
    ),
    (
        "tag:yaml.org,2002:float",
        re.compile(
            r"^(?:[-+]?(?:\.[0-9]+|[0-9]+(?:\.[0-9]*)?)(?:[eE][-+]?[0-9]+)?"
            r"|[-+]?\.(?:inf|Inf|INF)|\.(?:nan|NaN|NAN))$"
        ),
        list("-+.0123456789"),
    ),
    # "" as a first character: the empty plain scalar (``key:``) is null.
    ("tag:yaml.org,2002:null", re.compile(r"^(?:~|null|Null|NULL|)$"), [*"~nN", ""]),
)


class _Yaml12Resolver(yaml.resolver.BaseResolver):
    """Implicit tags of the YAML 1.2 core schema (PyYAML ships only the 1.1 ones)."""

    yaml_implicit_resolvers: ClassVar[dict] = {}


for _tag, _regexp, _first in _YAML12_RESOLVERS:
    _Yaml12Resolver.add_implicit_resolver(_tag, _regexp, _first)


class _StrictConstructor(yaml.constructor.SafeConstructor):
    """SafeConstructor with YAML 1.2 numbers and an error for duplicate mapping keys."""

    def construct_mapping(self, node, deep=False):
        if not isinstance(node, yaml.MappingNode):
            raise yaml.constructor.ConstructorError(
                None, None, f"expected a mapping node, but found {node.id}", node.start_mark
            )
        seen: dict[Any, Any] = {}
        for key_node, _ in node.value:
            key = self.construct_object(key_node, deep=deep)
            try:
                duplicate = key in seen
            except TypeError:
                raise yaml.constructor.ConstructorError(
                    "while constructing a mapping",
                    node.start_mark,
                    "found an unhashable key",
                    key_node.start_mark,
                ) from None
            if duplicate:
                raise yaml.constructor.ConstructorError(
                    "while constructing a mapping",
                    node.start_mark,
                    f"duplicate key {key!r} (first at line {seen[key].line + 1})",
                    key_node.start_mark,
                )
            seen[key] = key_node.start_mark
        return super().construct_mapping(node, deep=deep)

    def construct_yaml_int(self, node):
        text = self.construct_scalar(node)
        if text.startswith("0o"):
            return int(text[2:], 8)
        if text.startswith("0x"):
            return int(text[2:], 16)
        return int(text)

    def construct_yaml_float(self, node):
        text = self.construct_scalar(node).lower()
        if text.lstrip("+-") == ".inf":
            return -math.inf if text.startswith("-") else math.inf
        if text == ".nan":
            return math.nan
        return float(text)

    def construct_yaml_bool(self, node):
        return self.construct_scalar(node).lower() == "true"


_StrictConstructor.add_constructor("tag:yaml.org,2002:int", _StrictConstructor.construct_yaml_int)
_StrictConstructor.add_constructor(
    "tag:yaml.org,2002:float", _StrictConstructor.construct_yaml_float
)
_StrictConstructor.add_constructor("tag:yaml.org,2002:bool", _StrictConstructor.construct_yaml_bool)


class StrictYamlLoader(
    yaml.reader.Reader,
    yaml.scanner.Scanner,
    yaml.parser.Parser,
    yaml.composer.Composer,
    _StrictConstructor,
    _Yaml12Resolver,
):
    """PyYAML loader: YAML 1.2 core schema, safe constructors, duplicate keys refused."""

    def __init__(self, stream) -> None:
        yaml.reader.Reader.__init__(self, stream)
        yaml.scanner.Scanner.__init__(self)
        yaml.parser.Parser.__init__(self)
        yaml.composer.Composer.__init__(self)
        _StrictConstructor.__init__(self)
        _Yaml12Resolver.__init__(self)


if yaml.__with_libyaml__:
    # libyaml composes ~10x faster than the pure-Python parser: what keeps an oversized document
    # from taking seconds before its size is known. Same resolver and constructor.
    class _CStrictYamlLoader(yaml.cyaml.CParser, _StrictConstructor, _Yaml12Resolver):
        def __init__(self, stream) -> None:
            yaml.cyaml.CParser.__init__(self, stream)
            _StrictConstructor.__init__(self)
            _Yaml12Resolver.__init__(self)

    _LOADER: type = _CStrictYamlLoader
else:  # pragma: no cover - PyYAML wheels ship libyaml
    _LOADER = StrictYamlLoader


def _expanded_size(root: yaml.Node, max_nodes: int, path: Path | str) -> int:
    """Number of nodes with aliases expanded (memoised per node, so linear in the graph)."""
    sizes: dict[int, int] = {}
    on_stack: set[int] = set()

    def size(node: yaml.Node) -> int:
        key = id(node)
        if key in sizes:
            return sizes[key]
        if key in on_stack:
            raise InputFileError(path, "recursive alias (a node that contains itself)")
        on_stack.add(key)
        total = 1
        if isinstance(node, yaml.SequenceNode):
            for child in node.value:
                total += size(child)
                if total > max_nodes:
                    break
        elif isinstance(node, yaml.MappingNode):
            for k, v in node.value:
                total += size(k) + size(v)
                if total > max_nodes:
                    break
        on_stack.discard(key)
        if total > max_nodes:
            raise InputFileError(
                path,
                f"document too large: more than {max_nodes} values with aliases expanded "
                "(an alias bomb or an oversized list)",
            )
        sizes[key] = total
        return total

    return size(root)


def _yaml_message(exc: yaml.YAMLError) -> str:
    mark = getattr(exc, "problem_mark", None)
    problem = getattr(exc, "problem", None) or str(exc)
    where = f" at line {mark.line + 1}, column {mark.column + 1}" if mark is not None else ""
    return f"not valid YAML: {problem}{where}"


def load_yaml_text(
    text: str, path: Path | str = "<yaml>", max_nodes: int = DEFAULT_MAX_NODES
) -> Any:
    """Parse one YAML document strictly (see the module docstring); raises
    :class:`InputFileError` naming ``path`` with the line of the problem."""
    separators = text.count(",") + text.count("\n")
    if separators > max_nodes:
        # cheap bound before parsing: every value but one is preceded by a comma or a newline
        raise InputFileError(
            path, f"document too large: about {separators} values, more than {max_nodes}"
        )
    loader = _LOADER(text)
    try:
        node = loader.get_single_node()
        if node is None:
            return None
        _expanded_size(node, max_nodes, path)
        return loader.construct_document(node)
    except yaml.YAMLError as exc:
        raise InputFileError(path, _yaml_message(exc)) from None
    except RecursionError:
        raise InputFileError(path, "nested too deeply to be read") from None
    finally:
        loader.dispose()


def load_yaml_file(
    path: Path | str, max_bytes: int = DEFAULT_MAX_BYTES, max_nodes: int = DEFAULT_MAX_NODES
) -> Any:
    """:func:`read_text_file` then :func:`load_yaml_text`."""
    return load_yaml_text(read_text_file(path, max_bytes), path, max_nodes)


# ---------------------------------------------------------------------------------------- JSON
def _no_duplicates(path: Path | str):
    def hook(pairs: list[tuple[str, Any]]) -> dict[str, Any]:
        out: dict[str, Any] = {}
        for key, value in pairs:
            if key in out:
                raise InputFileError(path, "duplicate key in a JSON object", field=key)
            out[key] = value
        return out

    return hook


def _no_constant(path: Path | str):
    def hook(name: str) -> Any:
        raise InputFileError(path, f"non-standard JSON constant {name} (JSON has no NaN/Infinity)")

    return hook


def load_json_text(text: str, path: Path | str = "<json>", allow_nan: bool = False) -> Any:
    """Parse JSON strictly: duplicate keys refused, and the non-standard ``NaN``/``Infinity``
    unless ``allow_nan`` (a file written by Python's ``json`` with undefined metrics has them;
    the caller then checks the fields that must be finite)."""
    constant = {"parse_constant": _no_constant(path)} if not allow_nan else {}
    try:
        return json.loads(text, object_pairs_hook=_no_duplicates(path), **constant)
    except json.JSONDecodeError as exc:
        raise InputFileError(
            path, f"not valid JSON: {exc.msg} at line {exc.lineno}, column {exc.colno}"
        ) from None
    except RecursionError:
        raise InputFileError(path, "nested too deeply to be read") from None


def load_json_file(
    path: Path | str, max_bytes: int = DEFAULT_MAX_BYTES, allow_nan: bool = False
) -> Any:
    """:func:`read_text_file` then :func:`load_json_text`."""
    return load_json_text(read_text_file(path, max_bytes), path, allow_nan)


def check_finite_tree(value: Any, path: Path | str, where: str = "") -> None:
    """Raise :class:`InputFileError` at the first non-finite float in nested lists/mappings."""
    if isinstance(value, float) and not math.isfinite(value):
        raise InputFileError(path, f"must be a finite number, got {value}", field=where or "-")
    if isinstance(value, dict):
        for k, v in value.items():
            check_finite_tree(v, path, f"{where}.{k}" if where else str(k))
    elif isinstance(value, list):
        for i, v in enumerate(value):
            check_finite_tree(v, path, f"{where}[{i}]")
