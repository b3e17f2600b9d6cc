"""Typed simulator errors, each with a message a user can act on."""

from __future__ import annotations


class SimulatorError(Exception):
    """Base class of every error the simulator raises on purpose."""


class ScenarioError(SimulatorError, ValueError):
    """The scenario file cannot be flown. `field` names the offending input, e.g. 'uavs[2].id'."""

    def __init__(self, field: str, message: str):
        super().__init__(f"scenario {field}: {message}")
        self.field = field
        self.message = message


class ConfigError(SimulatorError, ValueError):
    """A simulator setting is invalid (bad URL, step too coarse for the turn radius, ...)."""
