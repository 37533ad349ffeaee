"""Offline evaluation of deck predictors: scoring on simulated runs and recorded logs, and the predictability bound.

Not flight code: it may use the simulator to make runs and the bound to judge them.
"""
