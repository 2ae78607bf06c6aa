"""Configuration: the base of every stage's pydantic model and how YAML becomes one.

The rig file's model moved to :mod:`anomap.rig`; ``from anomap.config import Rig`` keeps working
for one release.
"""

from typing import Any

_MOVED_TO_RIG = ("Rig", "Sensor", "load_rig")


def __getattr__(name: str) -> Any:
    if name in _MOVED_TO_RIG:
        from anomap.rig import model

        return getattr(model, name)
    msg = f"module {__name__!r} has no attribute {name!r}"
    raise AttributeError(msg)
