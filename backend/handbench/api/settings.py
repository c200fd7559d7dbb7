"""Service settings, from the environment (``HANDBENCH_*``)."""

from __future__ import annotations

from pathlib import Path

from pydantic_settings import BaseSettings, SettingsConfigDict


class Settings(BaseSettings):
    """``HANDBENCH_DATA_DIR``, ``HANDBENCH_HOST``, ``HANDBENCH_PORT``, ``HANDBENCH_ACCESS_TOKEN``
    (when set, every route needs ``Authorization: Bearer <token>``), ``HANDBENCH_CORS_ORIGIN``
    (the frontend's origin; none by default), ``HANDBENCH_MAX_UPLOAD_MB``,
    ``HANDBENCH_IMPORT_SAMPLE`` (import the sample session on first start),
    ``HANDBENCH_SAMPLE_DIR`` (that session's folder; default ``sample_data/simulated/S01`` of
    this checkout — an installed wheel has none, so the Docker image names its copy),
    ``HANDBENCH_FRONTEND_DIR`` (the built dashboard to serve at ``/``; default ``frontend/dist``
    of this checkout, served when it exists), ``HANDBENCH_SCHEDULER`` (a Dask scheduler,
    ``tcp://host:8786``, for studies and gain sweeps; default local processes),
    ``HANDBENCH_ALLOWED_HOSTS`` (comma-separated names the service is reached by, besides the
    loopback names and the bound address; ``*`` for any — behind a proxy that checks it),
    ``HANDBENCH_MAX_BODY_KB`` (any request body but an upload), ``HANDBENCH_MAX_HEADER_KB`` (the
    request line and headers together; more is answered 431), ``HANDBENCH_MAX_STAGED_IMPORTS`` and
    ``HANDBENCH_MAX_STAGED_IMPORT_MB`` (uploads waiting for their import to be confirmed, in number and
    bytes: beyond either the oldest go first; each is kept 6 hours at most), ``HANDBENCH_MAX_EVALUATORS``
    (the sessions whose intermediate results are kept in memory for live tuning, the most recently
    used; default 6).

    An empty access token is no token.  Bound beyond loopback (``0.0.0.0``, a LAN address) the
    service refuses to start without a token of at least 16 characters: it would serve
    subjects' recordings to the whole network."""

    model_config = SettingsConfigDict(env_prefix="HANDBENCH_")

    data_dir: Path = Path("handbench-data")
    host: str = "127.0.0.1"
    port: int = 8000
    access_token: str | None = None
    cors_origin: str | None = None
    max_upload_mb: int = 500
    import_sample: bool = True
    sample_dir: Path | None = None
    frontend_dir: Path | None = None
    scheduler: str | None = None
    allowed_hosts: str | None = None
    max_body_kb: int = 1024
    max_header_kb: int = 32
    max_staged_imports: int = 20
    max_evaluators: int = 6
    max_staged_import_mb: int = 4000


MIN_TOKEN_CHARS = 16


def check_exposure(settings: Settings) -> None:
    """Refuse (``ValueError``) limits that are not positive, and serving beyond loopback without
    a real access token."""
    from handbench.api.security import is_loopback

    for name, value in (("max_upload_mb", settings.max_upload_mb), ("max_body_kb", settings.max_body_kb),
                        ("max_header_kb", settings.max_header_kb), ("max_staged_imports", settings.max_staged_imports),
                        ("max_staged_import_mb", settings.max_staged_import_mb),
                        ("max_evaluators", settings.max_evaluators)):
        if value <= 0:
            raise ValueError(f"HANDBENCH_{name.upper()} must be positive, not {value}")
    if is_loopback(settings.host):
        return
    token = settings.access_token or ""
    if len(token) < MIN_TOKEN_CHARS:
        why = "without an access token" if not token else f"with an access token of {len(token)} characters"
        raise ValueError(f"refusing to serve on {settings.host} (reachable from other machines) {why}: set "
                         f"HANDBENCH_ACCESS_TOKEN to a secret of at least {MIN_TOKEN_CHARS} characters "
                         f"(e.g. `openssl rand -hex 24`), or bind to 127.0.0.1")
