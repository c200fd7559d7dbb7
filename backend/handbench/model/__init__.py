"""The 20-DoF hand model (data in ``shared/hand_model.json``) and its forward kinematics."""

from handbench.model.hand import HandModel, load_hand_model

__all__ = ["HandModel", "load_hand_model"]
