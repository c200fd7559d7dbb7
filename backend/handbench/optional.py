"""Optional packages, imported only where they are needed, with an error that says how to get them."""

from __future__ import annotations

__all__ = ["require_opensim"]


def require_opensim():
    """The ``opensim`` module (the optional extra), or an ``ImportError`` saying how to get it.
    Writing the exports never needs it; reading them back with OpenSim does (the tests), and so
    does the joint-angle method ``opensense`` (:mod:`handbench.export.opensense`)."""
    try:
        import opensim
    except ImportError as e:
        raise ImportError("OpenSim's Python package is not installed: pip install 'handbench[opensim]' "
                          "(in a checkout: pip install -e 'backend[opensim]'; OpenSim 4.6; scripts/setup installs it)") from e
    return opensim
