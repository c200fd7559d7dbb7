"""The 3D view: a skinned hand generated from the hand model, posed by forward kinematics, shown
through viser (one server per open session) and serialised into a self-contained replay."""

from handbench.viewer.mesh import SkinnedHand, hand_mesh
from handbench.viewer.scene import HAND_NAMES, HandScene, replay_html

__all__ = ["SkinnedHand", "hand_mesh", "HandScene", "HAND_NAMES", "replay_html"]
