"""What both FMU slaves share: step checks, input checks, state serialisation.

Runs inside the FMUs: standard library only.
"""
from __future__ import annotations

import json
import math
from typing import Any

__all__ = ["TIME_TOL", "step_error", "input_error", "state_to_bytes", "state_from_bytes", "JsonFMUState"]

#: Relative tolerance for comparing communication times.
TIME_TOL = 1e-9


def step_error(current_time: float, step_size: float, model_time: float) -> str | None:
    """Why a ``doStep(current_time, step_size)`` is invalid, or None if it is valid."""
    if not (isinstance(step_size, float) and math.isfinite(step_size) and step_size > 0):
        return f"communicationStepSize = {step_size!r} s is invalid: must be a finite number > 0"
    if not math.isfinite(current_time) or abs(current_time - model_time) > TIME_TOL * max(1.0, abs(model_time), step_size):
        return (f"currentCommunicationPoint = {current_time!r} s is invalid: must equal the FMU's current time "
                f"{model_time!r} s (steps must be contiguous; use fmi2SetFMUstate to go back)")
    return None


def input_error(name: str, value: Any) -> str | None:
    """Why ``value`` is not acceptable for the Real input ``name``, or None."""
    if not math.isfinite(value):
        return f"input {name} = {value!r} is invalid: must be a finite number (the previous value is kept)"
    return None


def state_to_bytes(state: dict) -> bytes:
    """JSON of the state's public keys (floats round-trip exactly through repr)."""
    return json.dumps({k: v for k, v in state.items() if not k.startswith("_")}).encode("utf-8")


def state_from_bytes(data: bytes) -> dict:
    return json.loads(bytes(data).decode("utf-8"))


class JsonFMUState:
    """Mixin for a pythonfmu slave: its FMU state (a dict) serialised as JSON."""

    @staticmethod
    def _fmu_state_to_bytes(state):
        return state_to_bytes(state)

    @staticmethod
    def _fmu_state_from_bytes(data):
        return state_from_bytes(data)
