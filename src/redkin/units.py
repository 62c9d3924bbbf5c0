"""Unit conversions used where a person reads numbers (CLI, tables, plots). Inside: SI, rad."""

MM = 1e3  # m -> mm
UM = 1e6  # m -> um


def to_mm(x):
    return x * MM


def to_um(x):
    return x * UM
