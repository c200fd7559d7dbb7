"""The realism profile's effects by name (:mod:`handbench.simulate.realism`), in a module of their
own: the command line lists them in its help without importing the simulator."""

from __future__ import annotations

__all__ = ["EFFECTS"]

#: effect name → its fields (the first ones are sizes; shape parameters such as time constants
#: follow and are not switches)
EFFECTS: dict[str, tuple[str, ...]] = {
    "skin_motion": ("skin_rotation_per_flexion", "skin_scatter_per_flexion", "skin_slide_m_per_rad",
                    "skin_scatter_tau_s"),
    "marker_offset": ("marker_offset_m",),
    "calibration_posture": ("calib_finger_sd_deg", "calib_thumb_sd_deg"),
    "palm_arch": ("palm_arch_deg",),
    "gyro_bias_change": ("gyro_bias_change_deg_s", "gyro_bias_change_tau_s"),
    "mag_disturbance": ("mag_disturbance_uT", "mag_disturbance_depth_m"),
    "packet_loss": ("packet_loss", "duplicate_rows", "packet_burst_rows"),
    "timestamp_jitter": ("timestamp_jitter_s",),
    "occlusion": ("occlusion_ring_little", "occlusion_excluded_grasps", "occlusion_thumb"),
    "vicon_noise": ("vicon_fluctuation_m", "vicon_label_swaps_per_min", "vicon_fluctuation_tau_s"),
}
