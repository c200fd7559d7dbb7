"""Request and response bodies (the OpenAPI schema the frontend's client is generated from)."""

from __future__ import annotations

from typing import Literal

from pydantic import BaseModel, Field

from handbench.filters import BEYOND_PAPER, PAPER_FILTERS
from handbench.filters.registry import registry

#: every registered filter (handbench.filters.registry: the paper's three, VQF beyond it, plug-ins)
FilterName = Literal[tuple(registry())]  # type: ignore[valid-type]
_ALL = list(PAPER_FILTERS + BEYOND_PAPER)
_PAPER = list(PAPER_FILTERS)


class EventInfo(BaseModel):
    """One labelled interval of a recording (a grasp held, a trial), glove time."""
    name: str
    start_s: float
    end_s: float
    label: str | None = None
    trial: int | None = None


class RecordingInfo(BaseModel):
    id: str
    kind: str
    duration_s: float
    events: int
    segments: list[EventInfo] = Field(default_factory=list, description="the recording's events (grasps, trials) on the glove's clock")
    has_vicon: bool
    missing_samples: int = Field(0, description="glove instants without a row (dropped packets)")
    gaps: list[list[float]] = Field(default_factory=list, description="the first 50 gaps, each [start, end] s glove time")
    imperfect: str = Field("", description="what placing the glove's rows on the time grid found, in words")


class SessionInfo(BaseModel):
    id: str
    subject: str
    name: str | None = Field(None, description="the user's name for the session (PATCH); else show the subject")
    created: float
    hand_length_m: float
    sensors: list[str]
    recordings: list[RecordingInfo]


class SessionUpdate(BaseModel):
    name: str = Field(min_length=1, max_length=200, pattern=r"\S", description="a name of the user's for the session")


#: the IMU joint-angle methods (handbench.kinematics.joints.METHODS)
JointMethod = Literal["anatomical", "relative", "paper", "opensense"]


class RunRequest(BaseModel):
    filters: list[FilterName] = Field(default_factory=lambda: list(_ALL), min_length=1,
                                      description="default: the paper's three and the comparators beyond it (VQF)")
    overrides: dict[FilterName, dict[str, float | bool | int]] = Field(
        default_factory=dict, description="gains per filter: {filter: {gain: value}} (/api/filters lists each filter's gains)")
    method: JointMethod = Field(
        "anatomical", description="IMU joint angles: anatomical (the fingers' flexion from the segments' tilts, free "
                                  "of heading drift; abduction and thumb from the relative rotation), relative (every "
                                  "DoF from the relative rotation), the paper's roll differences (flexion only), or opensense "
                                  "(OpenSim's IMU placement and inverse kinematics on the hand model; needs the server's "
                                  "opensim extra, and costs far more: docs/science.md)")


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
    method: JointMethod = Field("anatomical", description="joint angles, as in the run the dashboard shows")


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


class RepeatPerDof(BaseModel):
    dofs: list[str]
    range_deg: list[float | None]
    sd_deg: list[float | None]


class StaticPerDof(BaseModel):
    dofs: list[str]
    error_deg: list[float | None]


class GraspError(BaseModel):
    label: str
    trial: int
    pose_error_deg: float | None
    dof_error_deg: list[float | None] = Field(description="per DoF of static_per_dof.dofs")


class Metrics(BaseModel):
    """The paper's outcome measures (degrees; CPU time in s).  A run fills every field; a tune call
    the fields of its recording's kind."""
    repeat_flat_range_deg: float | None = None
    repeat_flat_sd_deg: float | None = None
    repeat_flat_per_dof: RepeatPerDof | None = None
    repeat_clenched_range_deg: float | None = None
    repeat_clenched_sd_deg: float | None = None
    repeat_clenched_per_dof: RepeatPerDof | None = None
    cpu_time_s: float | None = None
    static_dof_error_deg: float | None = None
    static_pose_error_deg: float | None = None
    static_per_dof: StaticPerDof | None = None
    static_per_grasp: list[GraspError] | None = None
    pointing_rmse_deg: float | None = None
    pointing_rmse_per_trial_deg: list[float | None] | None = None
    pointing_trials: list[list[float]] | None = Field(None, description="each trial's [start, end] glove time, s")


class AlgorithmResult(BaseModel):
    params: dict[str, float | bool | int]
    metrics: Metrics
    table_ii: dict[str, float | None]


class SyncInfo(BaseModel):
    """How a recording's VICON clock was put on the glove's (frame j at offset_s + j / (rate (1 + drift)))."""
    offset_s: float
    drift: float
    correlation: float | None = Field(None, description="peak correlation of the joint-angle rates (0–1); none when given")
    sharpness: float | None = Field(None, description="the peak over the best lag > 0.5 s away (≈ 1: ambiguous)")
    confidence: Literal["high", "medium", "low", "given"] = "high"
    source: Literal["estimated", "manifest"] = "estimated"
    note: str = ""


class Provenance(BaseModel):
    software: str
    input_sha256: str
    calibration_sha256: str
    joint_angles: str
    sync_reference: str
    data: dict = Field(default_factory=dict, description="{simulated, generator?, seed?, protocol?}: where the data come from")


class RunResult(BaseModel):
    session: str
    method: str
    hand_length_m: float | None = None
    algorithms: dict[FilterName, AlgorithmResult]
    sync: dict[str, SyncInfo]
    provenance: Provenance


class TuneResult(BaseModel):
    params: dict[str, float | bool | int]
    metrics: Metrics
    traces: Traces


class RunTraces(BaseModel):
    """The traces of one recording for every filter of a finished run."""
    run_id: str
    recording: str
    filters: dict[str, Traces]


class StudyRequest(RunRequest):
    filters: list[FilterName] = Field(default_factory=lambda: list(_PAPER), min_length=2,
                                      description="default: the paper's three (add a comparator beyond the paper to compare it too)")
    name: str = Field(min_length=1, max_length=200)
    session_ids: list[str] = Field(min_length=3, max_length=500, description="at least three subjects' sessions")


#: the export formats (handbench.export.FORMATS)
ExportFormat = Literal["csv", "mot", "sto", "c3d"]


class ExportRequest(RunRequest):
    """What to export of a stored session (docs/formats.md): every chosen filter's joint angles (and
    the optical reference's, where the recording has VICON) at these gains and with this method."""
    format: ExportFormat = Field(description="csv: tidy CSV; mot: OpenSim motions with the hand model (.osim); sto: "
                                             "OpenSense quaternion tables of the sensors' orientations; c3d: angle points "
                                             "and the glove's events")
    recordings: list[str] | None = Field(None, min_length=1, max_length=64,
                                         description="recording ids (default: the measured ones — repeatability, "
                                                     "static grasps, pointing)")


class StudyExportRequest(BaseModel):
    """What to export of a study: every session's angles in one zip, at the study's gains and method."""
    format: ExportFormat = Field(description="as for a session's export (docs/formats.md)")
    filters: list[FilterName] | None = Field(None, min_length=1, description="default: the study's filters")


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
    filters: list[FilterName] = Field(default_factory=lambda: list(_ALL), min_length=1,
                                      description="one hand per filter (and the optical reference)")
    t_s: float = Field(0.0, ge=0, allow_inf_nan=False, description="glove time to show, s")
    layout: Literal["side_by_side", "overlay"] = "side_by_side"
    overrides: dict[FilterName, dict[str, float | bool | int]] = Field(
        default_factory=dict, description="gains per filter for its hand (default: the paper's)")
    method: JointMethod = Field("anatomical", description="joint angles, as in the run")


class ViewerUpdate(BaseModel):
    t_s: float | None = Field(None, ge=0, allow_inf_nan=False, description="seek to this glove time, s")
    layout: Literal["side_by_side", "overlay"] | None = None


class ViewerState(BaseModel):
    session_id: str
    url: str = Field(description="the viewer page (through this service)")
    socket: str = Field(description="the viewer's websocket path with its key (a sandboxed page has no cookie: "
                                    "give it as viser's ?websocket= URL)")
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
    min: float = Field(description="the slider's low end")
    max: float = Field(description="the slider's high end")
    scale: Literal["linear", "log"] = Field(description="the slider's scale")
    accepts_min: float = Field(description="the lowest value the filter accepts (a typed-in value may leave the slider's range)")
    accepts_min_open: bool = Field(description="accepts_min itself is refused (the value must be greater)")
    accepts_max: float | None = Field(description="the highest value the filter accepts; null: no bound")


class MetricInfo(BaseModel):
    """One row of Table II (handbench.metrics.table_ii)."""
    field: str
    label: str = Field(description="as a table row names it")
    title: str = Field(description="the label with its unit")
    short: str = Field(description="as a sentence or a plot names it")
    unit: str
    digits: int = Field(description="decimals printed")
    kind: str = Field(description="the recording kind that gives it")
    family: Literal["parametric", "nonparametric"] = Field(description="RM-ANOVA + paired t, or Friedman + Wilcoxon")
    headline: bool = Field(description="the one number its recording kind is summed up by")
    paper: dict[str, list[float]] = Field(description="Kieliba et al.'s Table II: algorithm → [mean, SD]")


class FilterInfo(BaseModel):
    name: FilterName
    label: str
    color: str = Field(description="#rrggbb, the filter's colour in every plot and the 3D view")
    beyond_paper: bool = Field(description="not one of the filters Kieliba et al. compared")
    description: str = ""
    gains: list[GainInfo]


class TableRow(BaseModel):
    field: str
    label: str
    cells: list[str] = Field(description="mean ± SD per algorithm, formatted as in the report")
    test: str
    posthoc: str


class ExcludedSession(BaseModel):
    """A session a study had to leave out, and why."""
    session: str = Field(description="its id (its folder in the command line's report)")
    reason: str


class TwoWayEffect(BaseModel):
    """One effect of a two-way repeated-measures ANOVA."""
    F: float
    df1: float
    df2: float
    p: float
    eps_gg: float = Field(description="Greenhouse–Geisser ε")
    p_gg: float
    mauchly_W: float | None = Field(None, description="undefined (null) when subjects − 1 < the effect's df")
    mauchly_p: float | None = None
    corrected: bool = Field(description="sphericity rejected or undefined: df and p are GG-corrected")
    p_reported: float
    df1_reported: float
    df2_reported: float
    bf: float | None = Field(None, description="BF10 of the effect (Rouder et al. 2012; JASP's priors)")


class TwoWayRow(BaseModel):
    """One effect of a two-way ANOVA as the report prints it."""
    analysis: Literal["static_dof", "static_pose"]
    title: str
    effect: str
    text: str


class TwoWay(BaseModel):
    """A two-way RM-ANOVA, factor × algorithm (the paper's Figs. 6–7)."""
    factor: str = Field(description="DoF or pose")
    levels: list[str] = Field(description="the factor's levels in the test")
    levels_dropped: list[str] = Field(description="levels missing for some subject or algorithm, left out")
    skipped: str | None = Field(None, description="why no test was possible")
    a: TwoWayEffect | None = Field(None, description="the factor's main effect")
    b: TwoWayEffect | None = Field(None, description="the algorithm's main effect")
    interaction: TwoWayEffect | None = None
    n_subjects: int | None = None


class IccSummaryRow(BaseModel):
    """Internal consistency (beyond the paper) of one analysis and algorithm: the median ICC over the DoFs."""
    analysis: Literal["repeatability_flat", "repeatability_clenched", "against_optical"]
    what: str = Field(description="what the analysis compares, in words")
    algorithm: FilterName
    dofs: int
    icc2: str = Field(description="ICC(2,1), absolute agreement: median [range] over the DoFs")
    icc3: str = Field(description="ICC(3,1), consistency: median [range] over the DoFs")
    n: int = Field(description="targets")
    k: int = Field(description="raters")


class SynergyRow(BaseModel):
    """Kinematic synergies (beyond the paper) of one algorithm or the optical reference: per k, the
    variance the first k components explain and the largest principal angle to the optical reference's."""
    algorithm: str = Field(description="a filter's name, or 'optical'")
    cells: list[str]


class StudyStatistics(BaseModel):
    algorithms: list[FilterName]
    subjects: list[str]
    excluded: list[ExcludedSession] = Field(default_factory=list, description="sessions left out, with the reason")
    method: str
    table_ii: list[TableRow]
    tables: dict[str, list[list[float | None]]] = Field(description="per metric: subjects × algorithms")
    statistics: dict
    two_way: dict[Literal["static_dof", "static_pose"], TwoWay] = Field(
        default_factory=dict, description="DoF × algorithm and pose × algorithm (a study without static grasps: none)")
    two_way_table: list[TwoWayRow] = Field(default_factory=list, description="the two-way ANOVAs as the report prints them")
    figures: dict[str, dict] = Field(default_factory=dict, description="the report's figures (plotly figure dicts: data, layout)")
    icc_table: list[IccSummaryRow] = Field(default_factory=list, description="internal consistency, as the report prints it")
    synergy_ks: list[int] = Field(default_factory=list, description="the k of each synergy_table cell")
    synergy_table: list[SynergyRow] = Field(default_factory=list, description="kinematic synergies, as the report prints them")
    provenance: dict


class OptimisationRequest(BaseModel):
    objective: Literal["static_dof", "pointing_rmse", "mix"] = "static_dof"
    weight: float = Field(0.5, ge=0, le=1, description="mix: the weight of the static error")
    filters: list[FilterName] = Field(default_factory=lambda: list(_PAPER), min_length=1)
    grids: dict[FilterName, dict[str, list[float]]] = Field(
        default_factory=dict, description="replace a filter's grid: {filter: {gain: [values]}} (default: handbench's)")


class OptimisationInfo(BaseModel):
    id: str
    study_id: str
    status: Literal["queued", "running", "done", "failed"]
    params: OptimisationRequest
    progress: float
    step: str
    created: float
    finished: float | None = None
    error: str | None = None


class FilterOptimum(BaseModel):
    filter: FilterName
    gains: list[str]
    paper: dict
    in_sample: dict
    cv: dict
    per_subject_optimum: list[dict]
    n_points: int
    warnings: list[str] = Field(default_factory=list, description="the optimum on the grid's edge, per gain")


class OptimisationResult(BaseModel):
    objective: str
    weight: float
    subjects: list[str]
    executor: str
    filters: dict[str, FilterOptimum]
    table_ii_paper: list[TableRow] = Field(description="empty when only one filter was optimised")
    table_ii_tuned: list[TableRow]
    figures: dict[str, dict] = Field(description="plotly figures: the error surface (or curve) per filter")


# ---- importing a glove's own recordings (routes/imports.py; docs/bring-your-own-glove.md) ---------------

class ImportColumn(BaseModel):
    """One column of the mapping: ``sensor`` null = the sensor of the file it is in (``sensor_files``)."""
    column: str = Field(..., min_length=1, max_length=200)
    sensor: str | None = None
    quantity: Literal["gyr", "acc", "mag"]
    axis: Literal["x", "y", "z"]
    unit: str = Field(..., description="gyr: rad/s, deg/s; acc: m/s^2, g, mg, mm/s^2; mag: uT, nT, mT, T, G, mG; or "
                                       "counts (SI = (raw − offset) · scale · scale_unit)")
    scale: float | None = None
    scale_unit: str | None = None
    offset: float | None = None


class ImportTime(BaseModel):
    column: str | None = Field(None, description="the time column (null: every row at rate_hz)")
    unit: Literal["s", "ms", "us", "ns"] = "s"
    rate_hz: float | None = None


class ImportRates(BaseModel):
    gyr_hz: float | None = Field(None, description="the gyroscope's rate (null: measured from the time column)")
    acc_hz: float | None = Field(None, description="the accelerometer's and magnetometer's rate")


class ImportMapping(BaseModel):
    """The mapping as saved in JSON (``handbench import --mapping``)."""
    format: Literal["handbench-import-mapping"] = "handbench-import-mapping"
    version: Literal[1] = 1
    time: ImportTime = Field(default_factory=ImportTime)
    rates: ImportRates = Field(default_factory=ImportRates)
    sensor_files: dict[str, str] = Field(default_factory=dict, description="file name (no extension) → sensor")
    columns: list[ImportColumn] = Field(default_factory=list, max_length=4096)
    kinds: dict[str, str] = Field(default_factory=dict, description="recording id → kind")


class ImportRecording(BaseModel):
    id: str
    kind: str | None = Field(None, description="from the mapping or the recording's name; null: to be given")
    files: list[str]
    c3d: str | None = None
    events: str | None = None


class ImportProposal(BaseModel):
    """What the server read in an uploaded folder and the mapping it proposes."""
    id: str
    folder: str
    recordings: list[ImportRecording]
    mapping: ImportMapping
    open: list[str] = Field(default_factory=list, description="what the mapping does not say yet, each naming its file")
    guessed: dict[str, str] = Field(default_factory=dict, description="'file: column' → why its unit was taken from "
                                                                      "the values")
    ignored: list[str] = Field(default_factory=list, description="'file: column' not mapped")
    columns_by_file: dict[str, list[str]] = Field(default_factory=dict)
    sensors: list[str] = Field(default_factory=list, description="the hand model's sensor names")
    kinds: list[str] = Field(default_factory=list, description="the recording kinds")
    units: dict[str, list[str]] = Field(default_factory=dict, description="each quantity's units besides counts")


class ImportRequest(BaseModel):
    mapping: ImportMapping
    subject: str = Field(..., min_length=1, max_length=128)
    hand_length_m: float = Field(..., ge=0.10, le=0.30, description="wrist crease to middle fingertip")
    kinds: dict[str, str] = Field(default_factory=dict, description="recording id → kind (besides the mapping's)")


class CheckRecording(BaseModel):
    id: str
    kind: str
    duration_s: float
    events: int
    gyr_rate_hz: float
    acc_rate_hz: float
    imperfect: str = ""
    vicon_markers: int | None = None


class ImportProgress(BaseModel):
    step: str
    progress: float = Field(..., ge=0, le=1)


class ImportResult(BaseModel):
    """The stored session and ``handbench check``'s report on it (``check_text``: its lines)."""
    session: SessionInfo
    valid: bool
    recordings: list[CheckRecording]
    check_text: list[str]
    mapping: ImportMapping
