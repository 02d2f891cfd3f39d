"""Robots the controllers drive: the simulator with its reality-gap profile (and, later, the real robot)."""
