"""Trajectories (pose, velocity, acceleration at t), the tracking controller, error metrics."""
