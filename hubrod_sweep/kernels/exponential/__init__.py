"""The exponential method: the torque scene by Krogstad's ETDRK4 in fixed axes."""
