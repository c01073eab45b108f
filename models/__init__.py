"""The world the vehicle lives in: vehicle, currents, map, obstacles, curves, generators."""
