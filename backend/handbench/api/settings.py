"""Service settings, from the environment (``HANDBENCH_*``)."""

from __future__ import annotations

from pathlib import Path

from pydantic_settings import BaseSettings, SettingsConfigDict


class Settings(BaseSettings):
    """``HANDBENCH_DATA_DIR``, ``HANDBENCH_HOST``, ``HANDBENCH_PORT``, ``HANDBENCH_ACCESS_TOKEN``
    (when set, every route needs ``Authorization: Bearer <token>``), ``HANDBENCH_CORS_ORIGIN``
    (the frontend's origin; none by default), ``HANDBENCH_MAX_UPLOAD_MB``,
    ``HANDBENCH_IMPORT_SAMPLE`` (import the bundled sample session on first start),
    ``HANDBENCH_FRONTEND_DIR`` (the built dashboard to serve at ``/``; default ``frontend/dist``
    of this checkout, served when it exists), ``HANDBENCH_SCHEDULER`` (a Dask scheduler,
    ``tcp://host:8786``, for studies and gain sweeps; default local processes)."""

    model_config = SettingsConfigDict(env_prefix="HANDBENCH_")

    data_dir: Path = Path("handbench-data")
    host: str = "127.0.0.1"
    port: int = 8000
    access_token: str | None = None
    cors_origin: str | None = None
    max_upload_mb: int = 500
    import_sample: bool = True
    frontend_dir: Path | None = None
    scheduler: str | None = None
