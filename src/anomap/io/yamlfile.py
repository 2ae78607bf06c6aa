"""YAML out, atomically: the text from ``anomap.config.loading.dump_yaml``, written whole."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from anomap.config.loading import dump_yaml
from anomap.io.atomic import atomic_write_text


def save_yaml(path: Path, data: Any, *, header: str | None = None) -> Path:
    """Write ``data`` as YAML atomically (temp file beside it, then rename); returns ``path``."""
    return atomic_write_text(path, dump_yaml(data, header=header))
