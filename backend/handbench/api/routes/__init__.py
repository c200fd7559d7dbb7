"""One router per resource."""

from __future__ import annotations

from handbench.api.errors import ApiError
from handbench.filters import make_params


def check_overrides(filters, overrides) -> None:
    """Every gain names an evaluated filter and a valid field of its params: else a 422 naming it."""
    for name, gains in overrides.items():
        if name not in filters:
            raise ApiError(422, "invalid_request", f"gains given for {name}, which is not among filters", "overrides")
        try:
            make_params(name, gains)
        except ValueError as e:
            raise ApiError(422, "invalid_gain", str(e), f"overrides.{name}") from None
