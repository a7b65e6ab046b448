"""The PID autopilot and motor mixing of Appendix A, Eq. (A2)."""

from formation_dfd.autopilot.pid import AutopilotGains, mix_motors, saturate

__all__ = ["AutopilotGains", "mix_motors", "saturate"]
