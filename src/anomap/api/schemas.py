"""The API's response and request bodies (pydantic): what /docs shows and what every route
returns."""

from __future__ import annotations

from typing import Any

from pydantic import BaseModel, ConfigDict, Field


class Out(BaseModel):
    # NaN/inf never leave as numbers (the catalog stores the findings' NaN as null)
    model_config = ConfigDict(extra="ignore", allow_inf_nan=False)


class In(BaseModel):
    """A request body: no NaN/inf (docs/guarantees.md)."""

    model_config = ConfigDict(allow_inf_nan=False)


class Me(Out):
    id: int
    name: str
    is_admin: bool
    roles: dict[str, str] = Field(description="site id -> role")


class LoginIn(In):
    name: str = Field(min_length=1, max_length=200)
    password: str = Field(min_length=1, max_length=1000)


class LoginOut(Out):
    name: str
    csrf_token: str = Field(description="send it as X-CSRF-Token with every POST/DELETE")


class SiteOut(Out):
    id: int
    name: str
    inspections: int
    findings: int
    created_utc: str | None


class InspectionOut(Out):
    id: int
    site: str
    date: str | None
    ran_utc: str | None
    recording: str
    recording_digest: str | None
    platform: str | None
    producer: str
    anomap_version: str
    content_digest: str
    added_utc: str | None


class InspectionDetail(InspectionOut):
    outputs: dict[str, str] = Field(description="path -> sha256 (GET /api/blobs/{sha256})")
    findings: list[dict[str, int]]


class FindingOut(Out):
    id: int
    site: str
    asset_id: int
    kind: str
    label: str
    level: str
    status: str
    version: int
    center: list[float]
    first_inspection_id: int
    last_inspection_id: int
    updated_utc: str | None


class FindingPage(Out):
    total: int
    limit: int
    offset: int
    findings: list[FindingOut]


class Thumbnail(Out):
    path: str
    sha256: str


class ObservationOut(Out):
    inspection_id: int
    file_finding_id: int
    level: str
    center: list[float]
    values: dict[str, Any]
    measurements: dict[str, Any]
    thumbnails: list[Thumbnail]


class AuditOut(Out):
    user: str
    at_utc: str | None
    from_: str | None = Field(alias="from")
    to: str
    comment: str

    model_config = ConfigDict(populate_by_name=True, serialize_by_alias=True)


class FindingDetail(FindingOut):
    observations: list[ObservationOut]
    audit: list[AuditOut]


class StatusIn(In):
    status: str = Field(description="acknowledged, in_work, resolved or false_alarm")
    comment: str = Field(default="", max_length=10_000)


class CommentIn(In):
    text: str = Field(min_length=1, max_length=10_000)


class HistoryPoint(Out):
    finding_id: int
    inspection_id: int
    date: str | None
    level: str
    center: list[float]
    values: dict[str, Any]
    measurements: dict[str, Any]


class AssetHistory(Out):
    asset_id: int
    site_id: int
    kind: str
    label: str
    points: list[HistoryPoint]


class AddOut(Out):
    inspection_id: int
    site: str
    added: bool
    new_findings: int
    linked_findings: int
    blobs_written: int
    bytes_written: int


class WebhookIn(In):
    url: str = Field(max_length=2000)
    events: list[str] = Field(default_factory=lambda: ["alarm", "status"])


class WebhookOut(Out):
    id: int
    site_id: int
    url: str
    events: list[str]
    active: bool
    secret: str | None = Field(default=None, description="shown once, when the webhook is made")


class DeliveryOut(Out):
    id: int
    webhook_id: int
    event: str
    status: str
    attempts: int
    next_attempt_utc: str | None
    last_error: str | None
    created_utc: str | None
    payload: dict[str, Any]


class WorkOrder(Out):
    work_order_id: str
    asset: str
    asset_id: int
    location: str
    site: str
    priority: int
    due: str
    status: str
    kind: str
    level: str
    description: str
    link: str
    evidence: list[str]


class Problem(Out):
    detail: str
