"""Defect quantification on a labelled map (Charron et al. Sec. 3.3.2; docs/quantify.md)."""

from anomap.quantify.config import QuantifyConfig, SeverityRule
from anomap.quantify.measure import DefectMeasurement, quantify_defects, to_findings

__all__ = ["DefectMeasurement", "QuantifyConfig", "SeverityRule", "quantify_defects", "to_findings"]
