"""The sweep and pareto summaries say what each design variable's value is (issue 23's fresh-eyes
trial: "lambda1 = 0.686" read as a length), from the model file's own [design.variables]."""

from types import SimpleNamespace

import numpy as np

from redkin import load_model
from redkin.cli.explore import design_variable_lines, sweep_output
from redkin.design.variables import variable_meaning


def test_each_kind_of_variable_says_its_unit():
    """docs/model-files.md: a scale is dimensionless (numbers times x / default), a rotation in rad, an
    offset in the unit of the numbers it moves (m for points)."""
    assert variable_meaning({"default": 0.9, "scale": ["legs[1].platform[2]"]}) == \
        "dimensionless (its numbers times x / 0.9; 0.9 as in the file)"
    assert variable_meaning({"default": 0.5, "rotate": [{"axis": [0, 0, 1], "paths": ["legs[1].platform"]}]}) == "angle [rad]"
    assert variable_meaning({"default": 0.0, "offset": ["legs[4].joints[1].point[2]", "tool"]}) == "offset [m]"
    assert variable_meaning({"default": 0.0, "offset": ["legs[1].joints[2].value"]}) == "offset [m or rad, as the numbers it moves]"
    both = variable_meaning({"default": 1.0, "scale": ["legs[1].base"], "offset": ["legs[1].base[3]"]})
    assert both.startswith("dimensionless") and both.endswith("and offset [m]")


def test_the_sweep_summary_names_every_variable_with_its_meaning_and_bounds():
    model = load_model("6-UPS+1")
    variables = model.design["variables"]
    names = tuple(variables)
    res = SimpleNamespace(counts=lambda: {"ok": 1, "infeasible": 0, "failed": 0, "pending": 0}, store="s.zarr",
                          status=np.zeros(1), evaluations=1, batches=1, wall_seconds=0.1,
                          settings={"sampler": "sobol", "seed": 0}, names=names, feasible=np.ones(1, bool),
                          objectives={}, designs=np.array([[variables[n]["default"] for n in names]]))
    _, text = sweep_output(model, res)
    lines = text.splitlines()
    first = next(i for i, line in enumerate(lines) if line.startswith("variable "))
    for k, name in enumerate(names):
        line = lines[first + k]
        var = variables[name]
        assert f"{name}: " in line and var["description"] in line
        assert f"{float(var['lower']):g} .. {float(var['upper']):g}" in line
        assert ("angle [rad]" in line) == ("rotate" in var) and ("dimensionless" in line) == ("scale" in var)
    assert design_variable_lines(model, ()) == []
