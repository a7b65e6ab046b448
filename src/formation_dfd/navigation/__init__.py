"""Onboard navigation: how each vehicle turns its measurements into the signals it flies on."""

from formation_dfd.navigation.filters import NavigationParams, kalman_gains, steady_state_gain

__all__ = ["NavigationParams", "kalman_gains", "steady_state_gain"]
