"""The optical reference: marker preprocessing and joint angles from markers (Kieliba et al. §II.E.1)."""
