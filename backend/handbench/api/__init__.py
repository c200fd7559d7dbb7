"""The FastAPI service behind the dashboard: thin routes over :mod:`handbench.pipeline`."""
