"""Robustness: bad input, hostile networks, faults and crashes. Every test here is bounded in time."""
