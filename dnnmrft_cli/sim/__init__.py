"""Nonlinear multirotor simulation: vehicle, controller, trajectories and tracking metrics."""
