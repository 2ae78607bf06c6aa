"""The change-detection dataset file (STF-Inspector Sec. 2.2: 127 samples, 58 train / 69 test).

``dataset.yaml``::

    baselines: [baselines/b00, baselines/b01, baselines/b02]
    samples:
      - {recording: samples/s000, split: train, labels: {deformation: 1, leakage: 0}}
      - {recording: samples/s001, split: test, labels: {deformation: 0, leakage: 1}}

Paths are relative to the yaml's folder (absolute paths are kept). Each names an inspection
folder: the output of ``anomap sim plenum`` for one inspection (``recording``, ``rig.yaml``,
``truth/``), or a real recording with its ``rig.yaml``. Labels are the seed's multi-label
vector (Sec. 2.2): deformation (a foreign object counts) and leakage, 0 or 1.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Annotated, Literal

from pydantic import BaseModel, ConfigDict, Field

from anomap.config.loading import load_model, read_yaml
from anomap.errors import InputError
from anomap.inputs import first_repeat

Split = Literal["train", "test"]


class Labels(BaseModel):
    """The seed's label vector (Sec. 2.2): 1 = the fault is present."""

    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)

    deformation: Literal[0, 1]
    leakage: Literal[0, 1]


class SampleEntry(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)

    recording: Annotated[str, Field(min_length=1)]
    split: Split
    labels: Labels


class DatasetFile(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)

    baselines: Annotated[list[str], Field(min_length=1)]
    samples: Annotated[list[SampleEntry], Field(min_length=1)]


@dataclass(frozen=True, slots=True)
class Sample:
    """One test inspection: ``key`` (its path as written in the yaml), resolved ``path``,
    split and labels."""

    key: str
    path: Path
    split: Split
    deformation: int
    leakage: int


@dataclass(frozen=True, slots=True)
class Dataset:
    """A loaded dataset: the file, its baselines and samples with resolved paths."""

    path: Path
    baselines: tuple[Path, ...]
    samples: tuple[Sample, ...]

    def split(self, split: Split) -> tuple[Sample, ...]:
        return tuple(s for s in self.samples if s.split == split)


def _resolve(root: Path, text: str) -> Path:
    p = Path(text)
    return p if p.is_absolute() else (root / p)


def load_dataset(path: Path | str, *, check_paths: bool = True) -> Dataset:
    """Read and check a dataset yaml (module docstring). Raises InputError with one line
    naming the bad key, or the first path that does not exist."""
    p = Path(path)
    if not p.is_file():
        msg = f"dataset file {p} does not exist; give the dataset.yaml of `anomap change`"
        raise InputError(msg)
    data = read_yaml(p)
    model = load_model(DatasetFile, data, source=str(p), error=InputError)
    root = p.parent
    baselines = tuple(_resolve(root, b) for b in model.baselines)
    samples = tuple(
        Sample(
            s.recording,
            _resolve(root, s.recording),
            s.split,
            int(s.labels.deformation),
            int(s.labels.leakage),
        )
        for s in model.samples
    )
    # a repeated baseline would count twice in the mean over baselines (Eq. 5), and a sample
    # that is a baseline is compared with itself: both would bias the features silently
    repeat = first_repeat(baselines)
    if repeat is not None:
        i, j = repeat
        msg = (
            f"{p}: baseline {model.baselines[j]!r} is listed twice in 'baselines' (entries "
            f"{i + 1} and {j + 1}, the same folder); list each baseline once"
        )
        raise InputError(msg)
    repeat = first_repeat([s.path for s in samples])
    if repeat is not None:
        i, j = repeat
        msg = (
            f"{p}: sample {samples[j].key!r} is listed more than once in 'samples' (entries "
            f"{i + 1} and {j + 1}); each recording once"
        )
        raise InputError(msg)
    repeat = first_repeat([*baselines, *(s.path for s in samples)])
    if repeat is not None:
        b, j = repeat[0], repeat[1] - len(baselines)
        msg = (
            f"{p}: sample {samples[j].key!r} is also baseline {model.baselines[b]!r}; a sample "
            "is compared with the baselines, so keep it in one list only"
        )
        raise InputError(msg)
    if check_paths:
        for q in (*baselines, *(s.path for s in samples)):
            if not q.exists():
                msg = f"{p}: {q} does not exist; paths are relative to the dataset file's folder"
                raise InputError(msg)
    return Dataset(p, baselines, samples)
