"""Where the checkout keeps what the package reads beside its code: the bundled sample session
and the built dashboard."""

from __future__ import annotations

from pathlib import Path

__all__ = ["FRONTEND_DIST", "SAMPLE_SESSION"]

_CHECKOUT = Path(__file__).resolve().parents[2]
#: the simulated subject the service imports on first start (and the set-up's warm-up processes)
SAMPLE_SESSION = _CHECKOUT / "sample_data" / "simulated" / "S01"
#: the dashboard as ``scripts/setup`` builds it
FRONTEND_DIST = _CHECKOUT / "frontend" / "dist"
