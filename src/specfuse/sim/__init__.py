"""Closed-loop simulation: trials, touchdown, campaigns."""
