"""What every command shares: the --debug state, one-line messages, progress bars."""

from __future__ import annotations

import contextlib
import math
import sys
import time
from collections.abc import Callable, Iterable, Iterator, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated, Any

import typer

#: The recording argument and the rig option that the commands reading a recording share.
RecordingArg = Annotated[
    Path, typer.Argument(help="Bag (.bag, ROS 2 folder, .mcap, .db3) or folder recording.")
]
RigOpt = Annotated[Path, typer.Option("--rig", help="Rig file (sensors, topics, units).")]


@dataclass
class _State:
    debug: bool = False


STATE = _State()


def read_settings(
    config: Path | None, *, what: str, default_source: str
) -> tuple[dict[str, Any], str]:
    """The settings of a ``--config`` YAML as a dict (empty without one) and the name its
    errors go under (the file, or the command)."""
    from anomap.config.loading import read_yaml
    from anomap.errors import InputError

    if config is None:
        return {}, default_source
    loaded = read_yaml(config)
    if loaded is not None and not isinstance(loaded, dict):
        msg = f"{config}: expected a mapping of {what} settings at the top level"
        raise InputError(msg)
    return dict(loaded or {}), str(config)


def print_error(message: str) -> None:
    """One line on stderr: what is wrong and what to do."""
    sys.stderr.write(f"anomap: error: {message}\n")


def print_warning(message: str) -> None:
    sys.stderr.write(f"anomap: warning: {message}\n")


@contextlib.contextmanager
def progress_bar(
    description: str, *, delay_s: float = 2.0
) -> Iterator[Callable[[int, int | None], None]]:
    """A progress callback for library code; the bar appears only once work passes ``delay_s``.

    Drawn on stderr so ``--json`` output on stdout stays clean.
    """
    from rich.console import Console
    from rich.progress import (
        BarColumn,
        MofNCompleteColumn,
        Progress,
        TaskID,
        TextColumn,
        TimeElapsedColumn,
        TimeRemainingColumn,
    )

    console = Console(stderr=True)
    progress = Progress(
        TextColumn("[bold]{task.description}"),
        BarColumn(),
        MofNCompleteColumn(),
        TimeElapsedColumn(),
        TimeRemainingColumn(),
        console=console,
        transient=True,
    )
    start = time.monotonic()
    task: list[TaskID] = []

    def update(done: int, total: int | None) -> None:
        if not task:
            if time.monotonic() - start < delay_s or not console.is_terminal:
                return
            progress.start()
            task.append(progress.add_task(description, total=total))
        progress.update(task[0], completed=done, total=total)

    try:
        yield update
    finally:
        if task:
            progress.stop()


#: What each library stage is called on its progress bar.
STAGE_TEXT = {
    "rig": "reading the rig's calibration",
    "odometry": "odometry",
    "refinement": "loop closures",
    "map": "building the map",
    "thermal": "thermal images onto the map",
    "acoustic": "acoustic images onto the map",
}


class StageProgress:
    """One progress bar per stage, for the library's ``(stage, done, total)`` callback."""

    def __init__(self) -> None:
        self._stage: str | None = None
        self._stack = contextlib.ExitStack()
        self._update: Callable[[int, int | None], None] | None = None

    def __call__(self, stage: str, done: int, total: int | None) -> None:
        if stage != self._stage:
            self.close()
            self._stage = stage
            self._update = self._stack.enter_context(progress_bar(STAGE_TEXT.get(stage, stage)))
        if self._update is not None:
            self._update(done, total)

    def close(self) -> None:
        self._stack.close()
        self._stack = contextlib.ExitStack()
        self._update = None


def finite_float(text: str) -> float:
    """A float option's parser: NaN and ±inf are refused where a finite number is meant
    (``--voxel nan`` is a usage error, not a silent NaN in the results)."""
    try:
        value = float(text)
    except ValueError:
        msg = f"{text!r} is not a number"
        raise typer.BadParameter(msg) from None
    if not math.isfinite(value):
        msg = f"{text!r} is not a finite number"
        raise typer.BadParameter(msg)
    return value


def guard_output(
    out: Path | None,
    *,
    inputs: Iterable[Path | None],
    folder: bool,
    what: str = "output",
    resumable: bool = False,
) -> None:
    """Before any work: refuse an output that is an input, lies inside one or cannot be written
    (io/outputs.py), and name it for the message an interrupt prints."""
    from anomap.cli.signals import announce_output
    from anomap.io.outputs import check_output

    if out is None:
        return
    check_output(out, inputs=inputs, folder=folder, what=what)
    announce_output(out, resumable=resumable)


def guard_outputs(outputs: Mapping[str, Path | None], *, inputs: Iterable[Path | None]) -> None:
    """:func:`guard_output` for several files written by one command (``outputs``: what each
    is -> its path): each refused where it is an input or another of the outputs."""
    given = list(inputs)
    for what, path in outputs.items():
        others = [p for p in outputs.values() if p is not path]
        guard_output(path, inputs=[*given, *others], folder=False, what=what)
