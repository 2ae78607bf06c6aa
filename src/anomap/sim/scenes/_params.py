"""What every scene builder does with its arguments: parameters as a dataclass or a mapping
(``metadata["params"]`` read back from JSON rebuilds the same scene), and fault kinds checked."""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Mapping, Sequence
from typing import Any, TypeVar

from anomap.errors import InputError

P = TypeVar("P")


def _tuples(value: Any) -> Any:
    """JSON lists back into the tuples the frozen parameter dataclasses hold."""
    if isinstance(value, list):
        return tuple(tuple(x) if isinstance(x, list) else x for x in value)
    return value


def resolve_params(
    cls: type[P],
    params: P | Mapping[str, Any] | None,
    *,
    scene: str,
    convert: Mapping[str, Callable[[Any], Any]] | None = None,
) -> P:
    """``params`` as ``cls``: None gives the defaults; a mapping overrides them (lists become
    tuples; ``convert`` turns a key's value into its record type, e.g. dicts into PipeRun)."""
    if params is None:
        return cls()
    if isinstance(params, cls):
        return params
    assert isinstance(params, Mapping)
    names = {f.name for f in dataclasses.fields(cls)}  # type: ignore[arg-type]
    unknown = sorted(set(params) - names)
    if unknown:
        msg = (
            f"{scene}: unknown parameter(s) {', '.join(unknown)}; known: {', '.join(sorted(names))}"
        )
        raise InputError(msg)
    convert = convert or {}
    try:
        values = {k: convert[k](v) if k in convert else _tuples(v) for k, v in params.items()}
        return dataclasses.replace(cls(), **values)  # type: ignore[type-var]
    except TypeError as err:
        msg = f"{scene}: bad parameters: {err}"
        raise InputError(msg) from err


def check_faults(faults: Sequence[str], allowed: Sequence[str], *, scene: str) -> None:
    """Every fault kind is one the scene can inject."""
    if isinstance(faults, str):
        msg = (
            f"faults must be a sequence of fault kinds, not the string {faults!r}: use [{faults!r}]"
        )
        raise InputError(msg)
    for kind in faults:
        if kind not in allowed:
            choices = ", ".join(allowed)
            msg = f"scene {scene!r} cannot inject fault kind {kind!r}; use one of {choices}"
            raise InputError(msg)
