"""Defect quantification on a labelled map (Charron et al. Sec. 3.3.2; docs/quantify.md)."""

from anomap.quantify.config import CrackSupportConfig, QuantifyConfig, SeverityRule
from anomap.quantify.measure import (
    CrackScreen,
    DefectMeasurement,
    quantify_defects,
    screen_cracks,
    to_findings,
)

__all__ = [
    "CrackScreen",
    "CrackSupportConfig",
    "DefectMeasurement",
    "QuantifyConfig",
    "SeverityRule",
    "quantify_defects",
    "screen_cracks",
    "to_findings",
]
