"""The one base of every stage's settings model."""

from __future__ import annotations

from pydantic import BaseModel, ConfigDict


class StageModel(BaseModel):
    """A stage's settings: unknown keys are errors (a typo never silently means the default),
    values are frozen once loaded, NaN/inf are refused where a number is meant, and each field's
    attribute docstring is its description (what ``config.resolved.yaml`` readers see)."""

    model_config = ConfigDict(
        extra="forbid", frozen=True, allow_inf_nan=False, use_attribute_docstrings=True
    )
