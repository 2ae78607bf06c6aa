"""Loading YAML configuration into pydantic models, with errors a user can act on.

A pydantic ValidationError becomes one line that names the file, the key path, what is wrong and
the allowed keys or values (with a "did you mean" for typos).
"""

from __future__ import annotations

import difflib
from pathlib import Path
from typing import Any, TypeVar

import yaml
from pydantic import BaseModel, Tag, ValidationError

from anomap.errors import InputError
from anomap.inputs import MAX_YAML_BYTES, check_input_file

M = TypeVar("M", bound=BaseModel)


def _model_at(model: type[BaseModel], loc: tuple[str | int, ...]) -> type[BaseModel] | None:
    """The pydantic model that holds the key at ``loc`` (for listing its allowed keys)."""
    current: Any = model
    for part in loc:
        if not (isinstance(current, type) and issubclass(current, BaseModel)):
            return None
        field = current.model_fields.get(str(part))
        if field is None:
            # dict values (``sensors: {name: Sensor}``) are keyed by user names
            continue
        current = _innermost_model(field.annotation)
    return current if isinstance(current, type) and issubclass(current, BaseModel) else None


def _innermost_model(annotation: Any) -> Any:
    args = getattr(annotation, "__args__", ())
    if isinstance(annotation, type) and issubclass(annotation, BaseModel):
        return annotation
    for arg in args:
        found = _innermost_model(arg)
        if found is not None:
            return found
    return None


def _union_tags(annotation: Any) -> frozenset[str]:
    """The ``Tag`` names of a discriminated union anywhere inside ``annotation``."""
    tags = {m.tag for m in getattr(annotation, "__metadata__", ()) if isinstance(m, Tag)}
    for arg in getattr(annotation, "__args__", ()):
        tags |= _union_tags(arg)
    return frozenset(tags)


def _without_union_tags(
    model: type[BaseModel], loc: tuple[str | int, ...]
) -> tuple[str | int, ...]:
    """Drop the discriminator tags pydantic puts in paths (``intrinsics.fov.width``): the
    element after a field whose type is a tagged union, when it is one of the tags."""
    kept: list[str | int] = []
    current: Any = model
    tags: frozenset[str] = frozenset()
    for part in loc:
        if part in tags:
            tags = frozenset()
            continue
        tags = frozenset()
        kept.append(part)
        if isinstance(current, type) and issubclass(current, BaseModel):
            field = current.model_fields.get(str(part))
            if field is not None:
                tags = _union_tags(field.annotation)
                current = _innermost_model(field.annotation)
    return tuple(kept)


def _suggest(word: str, choices: list[str]) -> str:
    close = difflib.get_close_matches(word, choices, n=1, cutoff=0.6)
    return f" (did you mean {close[0]!r}?)" if close else ""


def describe_validation_error(err: ValidationError, *, model: type[BaseModel], source: str) -> str:
    """One line describing the first problem of ``err`` (and how many more there are)."""
    problems: list[str] = []
    # a typo'd key also shows as the right key "missing": report the typo first
    items = sorted(err.errors(), key=lambda e: e["type"] != "extra_forbidden")
    for item in items:
        loc = _without_union_tags(model, tuple(item["loc"]))
        path = ".".join(str(p) for p in loc)
        kind = item["type"]
        if kind == "extra_forbidden":
            parent = _model_at(model, loc[:-1])
            allowed = sorted(parent.model_fields) if parent else []
            key = str(loc[-1])
            text = f"unknown key {key!r} at {path}{_suggest(key, allowed)}"
            if allowed:
                text += f"; allowed keys: {', '.join(allowed)}"
        elif kind == "missing":
            text = f"missing key {path}"
        elif kind in ("literal_error", "enum"):
            expected = item.get("ctx", {}).get("expected", "")
            value = item.get("input")
            choices = [c.strip().strip("'") for c in str(expected).replace(" or ", ",").split(",")]
            hint = _suggest(str(value), choices) if isinstance(value, str) else ""
            text = f"{path}: {value!r} is not allowed{hint}; allowed values: {expected}"
        elif kind == "union_tag_invalid":
            expected = item.get("ctx", {}).get("expected_tags", "")
            tag = item.get("ctx", {}).get("tag", item.get("input"))
            text = f"{path}: unknown model {tag!r}; allowed: {expected}"
        else:
            message = item["msg"].removeprefix("Value error, ")
            text = f"{path}: {message}" if path else message
        problems.append(text)
    more = f" (and {len(problems) - 1} more problem(s))" if len(problems) > 1 else ""
    return f"{source}: {problems[0]}{more}"


_BaseLoader: Any = getattr(yaml, "CSafeLoader", yaml.SafeLoader)


class DuplicateKeyError(yaml.constructor.ConstructorError):
    """A mapping names one key more than once (``problem`` says which, where)."""


class _UniqueKeyLoader(_BaseLoader):  # type: ignore[misc]  # libyaml loader, untyped
    """The safe loader, but a key given twice in one mapping is an error: plain YAML lets the
    last one win, so a second ``lidar:`` would silently replace the first sensor."""

    def construct_document(self, node: yaml.Node) -> Any:
        self._root = node
        return super().construct_document(node)

    def construct_mapping(self, node: yaml.MappingNode, deep: bool = False) -> Any:
        lines: dict[Any, list[int]] = {}
        for key_node, _ in node.value:
            # merged keys (``<<: *base``) may be overridden on purpose; only explicit keys count
            if not isinstance(key_node, yaml.ScalarNode) or key_node.tag.endswith(":merge"):
                continue
            key = self.construct_object(key_node, deep=deep)
            lines.setdefault(key, []).append(key_node.start_mark.line + 1)
        for key, at in lines.items():
            if len(at) > 1:
                times = "twice" if len(at) == 2 else f"{len(at)} times"
                listed = "lines " + ", ".join(map(str, at[:-1])) + f" and {at[-1]}"
                if len(set(at)) == 1:  # a flow mapping, ``{a: 1, a: 2}``
                    listed = ("both" if len(at) == 2 else "all") + f" on line {at[0]}"
                where = _node_path(self._root, node)
                place = f"in {where!r}" if where else "at the top level"
                problem = f"key {key!r} appears {times} ({listed}) {place}; keep one"
                raise DuplicateKeyError(None, None, problem, node.start_mark)
        return super().construct_mapping(node, deep=deep)


def _node_path(root: yaml.Node, target: yaml.Node) -> str:
    """``sensors.lidar``: the keys from ``root`` down to ``target`` (only looked up on error)."""
    stack: list[tuple[yaml.Node, tuple[str, ...]]] = [(root, ())]
    seen: set[int] = set()
    while stack:
        node, path = stack.pop()
        if node is target:
            return ".".join(path)
        if id(node) in seen:  # aliases can make the tree a graph
            continue
        seen.add(id(node))
        if isinstance(node, yaml.MappingNode):
            stack.extend((v, (*path, str(k.value))) for k, v in node.value)
        elif isinstance(node, yaml.SequenceNode):
            stack.extend((v, (*path, str(i))) for i, v in enumerate(node.value))
    return ""


def parse_yaml(text: str, *, source: str = "YAML", unique_keys: bool = True) -> Any:
    """``yaml.safe_load`` through libyaml when PyYAML was built with it (about 10x faster on
    the metadata and rig files read per recording); raises yaml.YAMLError like it.

    A key given twice in one mapping raises an InputError naming ``source``, both lines and the
    mapping, unless ``unique_keys`` is off (for files other tools write, such as rosbag2's
    metadata.yaml, which anomap reads but the user does not edit).
    """
    if not unique_keys:
        return yaml.load(text, Loader=_BaseLoader)
    try:
        return yaml.load(text, Loader=_UniqueKeyLoader)
    except DuplicateKeyError as err:
        msg = f"{source}: {err.problem}"
        raise InputError(msg) from err


def yaml_error_text(err: yaml.YAMLError) -> str:
    """Where and what a YAML parse error is, in one line to follow "invalid YAML":
    `` at line L, column C: problem`` (or ``: problem`` without a position). PyYAML's own text
    spans several lines and names an ``<unicode string>`` instead of the file."""
    mark = getattr(err, "problem_mark", None)
    where = f" at line {mark.line + 1}, column {mark.column + 1}" if mark else ""
    problem = getattr(err, "problem", None) or str(err).splitlines()[0]
    return f"{where}: {problem}"


def read_yaml(path: Path, *, max_bytes: int | None = None) -> Any:
    """Parse a YAML file, with an InputError naming the file and line on failure.

    A file larger than ``max_bytes`` (None: :data:`anomap.inputs.MAX_YAML_BYTES`, 4 MiB) or not
    a regular file (a device, a FIFO) is refused before it is read."""
    if not path.exists():
        msg = f"{path} does not exist; check the path"
        raise InputError(msg)
    limit = MAX_YAML_BYTES if max_bytes is None else max_bytes
    check_input_file(path, what="YAML file", max_bytes=limit)
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as err:
        msg = f"cannot read {path}: {err}"
        raise InputError(msg) from err
    try:
        return parse_yaml(text, source=str(path))
    except yaml.YAMLError as err:
        msg = f"{path}: invalid YAML{yaml_error_text(err)}"
        raise InputError(msg) from err


def load_model(model: type[M], data: Any, *, source: str, error: type[InputError]) -> M:
    """Validate ``data`` as ``model``; a failure becomes ``error`` with a one-line message."""
    if not isinstance(data, dict):
        msg = f"{source}: expected a mapping of keys at the top level, got {type(data).__name__}"
        raise error(msg)
    try:
        return model.model_validate(data)
    except ValidationError as err:
        msg = describe_validation_error(err, model=model, source=source)
        raise error(msg) from err


def dump_yaml(data: Any, *, header: str | None = None) -> str:
    """``data`` as YAML text (keys in their order), after ``header`` (a comment) if one is given.

    Pure: writing the file is ``anomap.io.yamlfile.save_yaml``.
    """
    return (header + "\n" if header else "") + yaml.safe_dump(data, sort_keys=False)
