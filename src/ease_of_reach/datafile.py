"""Reading the package's data files (scenes, arm files): YAML or JSON, duplicate keys refused, and every
error one line ``{file}: {field}: {message}``. The one-line formatter of pydantic errors lives here
too, for every validated file (scenes, arm files, model files). A leaf module: it imports nothing of the
package but :mod:`ease_of_reach.errors`.
"""

from __future__ import annotations

import json
import os
import re
from pathlib import Path
from typing import Any, Sequence

import yaml

from .errors import SceneError

__all__ = ["describe_validation_error", "describe_errors", "read_data_file", "data_error", "type_name"]

#: The tags of the tagged unions in the package's files (a scene's obstacle ``shape``): pydantic puts
#: the tag in an error's location after the list index (``obstacles.0.box.size``), the message leaves it out.
UNION_TAGS = frozenset({"box", "cylinder", "mesh", "points"})


def _format_loc(loc: Sequence[Any]) -> str:
    parts: list[str] = []
    prev_was_index = False
    for item in loc:
        if isinstance(item, int):
            parts.append(f"[{item}]")
            prev_was_index = True
            continue
        if prev_was_index and item in UNION_TAGS:
            # pydantic inserts the tagged-union tag after the list index: obstacles.0.box.size
            prev_was_index = False
            continue
        parts.append(f".{item}" if parts else str(item))
        prev_was_index = False
    return "".join(parts) or "<top level>"


def type_name(value: Any) -> str:
    return "null" if value is None else type(value).__name__


def describe_validation_error(err: dict[str, Any]) -> tuple[str, str]:
    """(field path, message) for one pydantic error."""
    kind = err["type"]
    loc = list(err.get("loc", ()))
    ctx = err.get("ctx") or {}
    value = err.get("input")
    if kind == "scene_overlap":
        return ctx["field"], ctx["detail"]
    if kind == "subfield_error":  # a model validator's words about one of its fields
        prefix = _format_loc(loc)
        return (ctx["field"] if prefix == "<top level>" else f"{prefix}.{ctx['field']}"), ctx["detail"]
    if kind == "missing":
        if loc and isinstance(loc[-1], int) and isinstance(value, (list, tuple)):
            return _format_loc(loc[:-1]), f"too few values (got {len(value)})"
        return _format_loc(loc), "field required"
    if kind == "extra_forbidden":
        return _format_loc(loc), "unknown field"
    if kind in ("union_tag_invalid", "union_tag_not_found"):
        field = _format_loc([*loc, "shape"])
        if kind == "union_tag_not_found":
            return field, f"field required (one of {', '.join(repr(t) for t in sorted(UNION_TAGS))})"
        return field, f"unknown shape {ctx.get('tag')!r} (expected one of {ctx.get('expected_tags')})"
    if kind == "finite_number":
        return _format_loc(loc), "must be a finite number"
    if kind == "greater_than":
        return _format_loc(loc), f"must be > {ctx.get('gt')} (got {value!r})"
    if kind == "greater_than_equal":
        return _format_loc(loc), f"must be >= {ctx.get('ge')} (got {value!r})"
    if kind == "float_type":
        return _format_loc(loc), f"must be a number (got {type_name(value)} {value!r})"
    if kind == "int_type":
        return _format_loc(loc), f"must be an integer (got {type_name(value)} {value!r})"
    if kind in ("tuple_type", "list_type"):
        return _format_loc(loc), f"must be a list (got {type_name(value)})"
    if kind == "too_long":
        return _format_loc(loc), f"too many values (expected {ctx.get('max_length')}, got {ctx.get('actual_length')})"
    if kind == "too_short":
        return _format_loc(loc), f"too few values (expected {ctx.get('min_length')}, got {ctx.get('actual_length')})"
    if kind in ("model_type", "model_attributes_type", "dict_type"):
        return _format_loc(loc), f"must be a mapping (got {type_name(value)})"
    if kind == "value_error" and ctx.get("error") is not None:  # a validator's own words
        return _format_loc(loc), str(ctx["error"])
    msg = str(err.get("msg", kind))
    return _format_loc(loc), (msg[:1].lower() + msg[1:]) if msg else kind


def describe_errors(errors: Sequence[dict[str, Any]], default: str, model: type | None = None) -> tuple[str, str]:
    """(field path, message) for a validation's errors: the first one's (:func:`describe_validation_error`;
    ``default`` where there is none), and for a required field that is missing, an unknown field beside it
    named too (``table.height`` missing and ``table.heigth`` given is a typo, not an omission); for an
    unknown field, the known field of ``model`` (the pydantic model validated) it is closest to, if one is
    close (``target.heigth``: "a misspelling of height?")."""
    if not errors:
        return "<top level>", default
    field, message = describe_validation_error(errors[0])
    if errors[0]["type"] == "missing":
        parent = list(errors[0].get("loc", ()))[:-1]
        beside = [e for e in errors[1:] if e["type"] == "extra_forbidden" and list(e.get("loc", ()))[:-1] == parent]
        if beside:
            message += f" ({_format_loc(beside[0]['loc'])} is there, an unknown field: a misspelling?)"
    elif errors[0]["type"] == "extra_forbidden" and model is not None:
        loc = list(errors[0].get("loc", ()))
        known = _fields_at(model, loc[:-1])
        if known and isinstance(loc[-1], str):
            import difflib

            near = difflib.get_close_matches(loc[-1], known, n=1, cutoff=0.7)
            if near:
                message += f" (a misspelling of {near[0]}?)"
    return field, message


def _fields_at(model: type, loc: list) -> list[str] | None:
    """The field names of the pydantic model found at ``loc`` (field names and list indices) inside
    ``model``, following each field's annotation (a model, or a model in an optional, a union, a list or a
    tuple: the first such); None where none is found."""
    import typing

    from pydantic import BaseModel

    def models_in(tp) -> list:
        if isinstance(tp, type) and issubclass(tp, BaseModel):
            return [tp]
        return [m for a in typing.get_args(tp) for m in models_in(a)]

    def tagged(m, tag) -> bool:  # a union's member named by its tag (a Literal field's value: "box")
        return any(tag in typing.get_args(f.annotation) for f in m.model_fields.values()
                   if typing.get_origin(f.annotation) is typing.Literal)

    current = [model]
    for part in loc:
        if isinstance(part, int):
            continue  # an index into a list or tuple of models
        have = [m for m in current if part in m.model_fields]
        if have:
            current = models_in(have[0].model_fields[part].annotation)
        else:
            current = [m for m in current if tagged(m, part)]
        if not current:
            return None
    return list(current[0].model_fields) or None


def data_error(source: str, field: str, message: str) -> SceneError:
    """The one-line error of a data file: ``{source}: {field}: {message}``."""
    return SceneError(f"{source}: {field}: {message}", source=source, field=field)


class _UniqueKeyLoader(yaml.SafeLoader):
    """Safe YAML loader that rejects duplicate mapping keys."""


def _construct_unique_mapping(loader: _UniqueKeyLoader, node: yaml.MappingNode, deep: bool = False) -> dict:
    seen: set[Any] = set()
    for key_node, _ in node.value:
        key = loader.construct_object(key_node, deep=deep)
        try:
            duplicate = key in seen
        except TypeError:  # unhashable key; let the default constructor report it
            break
        if duplicate:
            raise yaml.constructor.ConstructorError(
                None, None, f"duplicate key {key!r}", key_node.start_mark
            )
        seen.add(key)
    return loader.construct_mapping(node, deep=deep)


_UniqueKeyLoader.add_constructor(yaml.resolver.BaseResolver.DEFAULT_MAPPING_TAG, _construct_unique_mapping)
# YAML 1.2's floats that PyYAML (YAML 1.1) reads as strings: an exponent without a dot or without a
# sign (``1e-9``, ``2.5e3``); its own resolver keeps the rest (and every int) as they were.
_UniqueKeyLoader.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(r"^[-+]?(?:[0-9][0-9_]*(?:\.[0-9_]*)?|\.[0-9_]+)[eE][-+]?[0-9]+$"),
    list("-+0123456789."),
)


#: The largest data file read (bytes): a scene of :data:`~ease_of_reach.scene.MAX_OBSTACLES` boxes is
#: about 100 kB.
MAX_FILE_BYTES = 2 * 1024 * 1024

#: The deepest nesting of lists and mappings a data file may have (a scene needs 4).
MAX_DEPTH = 32


def _depth_error(data: Any, source: str) -> None:
    """Raise if ``data`` nests deeper than :data:`MAX_DEPTH` (walked without recursion)."""
    stack = [(data, 1)]
    while stack:
        v, d = stack.pop()
        if isinstance(v, (dict, list)):
            if d > MAX_DEPTH:
                raise data_error(source, "<file>", f"nested deeper than {MAX_DEPTH} levels")
            stack.extend((x, d + 1) for x in (v.values() if isinstance(v, dict) else v))


def _parse_text(text: str, source: str, as_json: bool) -> Any:
    try:
        data = _parse(text, source, as_json)
    except RecursionError:
        raise data_error(source, "<file>", f"nested too deeply (more than {MAX_DEPTH} levels are refused)") from None
    _depth_error(data, source)
    return data


def _parse(text: str, source: str, as_json: bool) -> Any:
    if as_json:
        try:
            return json.loads(text)
        except json.JSONDecodeError as exc:
            raise data_error(source, f"line {exc.lineno}, column {exc.colno}", f"invalid JSON: {exc.msg}") from None
    try:
        return yaml.load(text, Loader=_UniqueKeyLoader)  # noqa: S506 - a SafeLoader subclass
    except yaml.MarkedYAMLError as exc:
        mark = exc.problem_mark or exc.context_mark
        where = f"line {mark.line + 1}, column {mark.column + 1}" if mark is not None else "<file>"
        problem = exc.problem or exc.context or "malformed"
        raise data_error(source, where, f"invalid YAML: {problem}") from None
    except yaml.YAMLError as exc:
        raise data_error(source, "<file>", f"invalid YAML: {exc}") from None


def read_data_file(path: str | os.PathLike[str]) -> Any:
    """The parsed content of a .yaml/.yml/.json file (other suffixes are parsed as YAML, duplicate keys
    rejected); an unreadable, malformed, too large (:data:`MAX_FILE_BYTES`) or too deeply nested
    (:data:`MAX_DEPTH`) file is a :class:`SceneError` naming it."""
    source = os.fspath(path)
    p = Path(source)
    try:
        if p.is_file() and p.stat().st_size > MAX_FILE_BYTES:
            raise data_error(source, "<file>", f"{p.stat().st_size:,} bytes: larger than the {MAX_FILE_BYTES:,} "
                             "bytes a data file may have")
        with p.open("rb") as f:  # at most the limit (a pipe or device has no size)
            raw = f.read(MAX_FILE_BYTES + 1)
        if len(raw) > MAX_FILE_BYTES:
            raise data_error(source, "<file>", f"larger than the {MAX_FILE_BYTES:,} bytes a data file may have")
        text = raw.decode("utf-8")
    except FileNotFoundError:
        raise data_error(source, "cannot read file", "No such file") from None
    except IsADirectoryError:
        raise data_error(source, "cannot read file", "is a directory") from None
    except UnicodeDecodeError as exc:
        raise data_error(source, "cannot read file", f"not UTF-8 text ({exc.reason} at byte {exc.start})") from None
    except OSError as exc:
        raise data_error(source, "cannot read file", exc.strerror or str(exc)) from None
    return _parse_text(text, source, as_json=p.suffix.lower() == ".json")
