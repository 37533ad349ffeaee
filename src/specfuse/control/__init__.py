"""Onboard stack: estimation, control, supervision."""
