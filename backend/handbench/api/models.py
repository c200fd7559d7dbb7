"""Request and response bodies (the OpenAPI schema the frontend's client is generated from)."""

from __future__ import annotations

from typing import Literal

from pydantic import BaseModel, Field

FilterName = Literal["ekf", "gncf", "madgwick"]


class RecordingInfo(BaseModel):
    id: str
    kind: str
    duration_s: float
    events: int
    has_vicon: bool


class SessionInfo(BaseModel):
    id: str
    subject: str
    created: float
    hand_length_m: float
    sensors: list[str]
    recordings: list[RecordingInfo]


class RunRequest(BaseModel):
    filters: list[FilterName] = Field(default_factory=lambda: ["ekf", "gncf", "madgwick"], min_length=1)
    overrides: dict[FilterName, dict[str, float | bool | int]] = Field(
        default_factory=dict, description="gains per filter, e.g. {\"madgwick\": {\"beta\": 0.05}}")
    method: Literal["anatomical", "paper"] = "anatomical"


class RunInfo(BaseModel):
    id: str
    session_id: str
    status: Literal["queued", "running", "done", "failed", "cancelled"]
    params: RunRequest
    progress: float
    step: str
    created: float
    finished: float | None = None
    error: str | None = None


class TuneRequest(BaseModel):
    filter: FilterName
    params: dict[str, float | bool | int] = Field(default_factory=dict, description="gains to change")
    recording: str


class EncodedArray(BaseModel):
    """A float32 array: ``data`` is base64 of its little-endian bytes in C order (see
    ``handbench.api.encoding``)."""
    dtype: Literal["float32"]
    shape: list[int]
    data: str


class Traces(BaseModel):
    """Joint angles (deg) of one recording, decimated for plotting: sample ``i`` lies at glove time
    ``t0_s + i / rate_hz``; arrays are ``[dofs, n]``."""
    t0_s: float
    rate_hz: float
    n: int
    dofs: list[str]
    imu_deg: EncodedArray
    optical_dofs: list[str] | None = None
    optical_deg: EncodedArray | None = Field(None, description="NaN where VICON saw no markers or did not record")
    vicon_offset_s: float | None = Field(None, description="glove time of VICON frame 0")
    vicon_drift: float | None = None


class TuneResult(BaseModel):
    params: dict
    metrics: dict
    traces: Traces


class RunTraces(BaseModel):
    """The traces of one recording for every filter of a finished run."""
    run_id: str
    recording: str
    filters: dict[str, Traces]


class StudyRequest(RunRequest):
    name: str = Field(min_length=1, max_length=200)
    session_ids: list[str] = Field(min_length=3, description="at least three subjects' sessions")


class StudyInfo(BaseModel):
    id: str
    name: str
    status: Literal["queued", "running", "done", "failed"]
    params: StudyRequest
    progress: float
    created: float
    finished: float | None = None
    error: str | None = None


class ViewerRequest(BaseModel):
    recording: str
    t_s: float = Field(0.0, ge=0, description="glove time to show, s")
    layout: Literal["side_by_side", "overlay"] = "side_by_side"
    overrides: dict[FilterName, dict[str, float | bool | int]] = Field(
        default_factory=dict, description="gains per filter for its hand (default: the paper's)")


class ViewerUpdate(BaseModel):
    t_s: float | None = Field(None, ge=0, description="seek to this glove time, s")
    layout: Literal["side_by_side", "overlay"] | None = None


class ViewerState(BaseModel):
    session_id: str
    url: str = Field(description="the viewer page (through this service)")
    recording: str | None
    t_s: float
    layout: Literal["side_by_side", "overlay"]
    hands: list[str]


class BonePoses(BaseModel):
    bones: list[str]
    wxyz: list[list[float]] = Field(description="segment → hand frame, per bone")
    position_m: list[list[float]]


class GainInfo(BaseModel):
    name: str
    label: str
    unit: str
    default: float = Field(description="the paper's value")
    min: float
    max: float
    scale: Literal["linear", "log"]


class FilterInfo(BaseModel):
    name: FilterName
    label: str
    gains: list[GainInfo]
