"""Result tables in the paper's forms (Tables 3, 4, 5), rendered as aligned text, CSV or
Markdown. Outer shell: numbers arrive in SI and are shown in micrometres here (TCP errors);
actuator quantities in their own unit (P actuators: m / mm, R actuators: rad / mrad), and
every index per unit actuator error says what that unit is (:func:`unit_error_note`, :func:`gain_units`)."""

from __future__ import annotations

import html

from ..formatting import fixed, value_range
from dataclasses import dataclass

UM = 1e6
AXES = ("x", "y", "z", "length")


@dataclass
class Table:
    title: str
    headers: list[str]
    rows: list[list]
    note: str = ""

    def _cells(self):
        def fmt(v):  # floats: 2 decimals (micrometres, %), never "-0.00"; NaN: an empty cell
            return fixed(v, 2, nan="") if isinstance(v, float) else str(v)

        return [[fmt(v) for v in row] for row in self.rows]

    def text(self) -> str:
        cells = self._cells()
        widths = [max(len(h), *(len(r[i]) for r in cells)) if cells else len(h) for i, h in enumerate(self.headers)]
        line = lambda r: "  ".join(c.rjust(w) if i else c.ljust(w) for i, (c, w) in enumerate(zip(r, widths)))
        out = [self.title, line(self.headers), "  ".join("-" * w for w in widths)] + [line(r) for r in cells]
        return "\n".join(out + ([self.note] if self.note else []))

    def csv(self) -> str:
        esc = lambda c: f'"{c}"' if "," in c else c
        return "\n".join(",".join(esc(c) for c in r) for r in [self.headers] + self._cells()) + "\n"

    def markdown(self) -> str:
        esc = lambda c: str(c).replace("|", "\\|")  # noqa: E731 (a "|e|" header must not split the cell)
        rows = [self.headers, ["---"] * len(self.headers)] + self._cells()
        md = "\n".join("| " + " | ".join(esc(c) for c in r) + " |" for r in rows)
        return f"**{self.title}**\n\n{md}\n" + (f"\n{self.note}\n" if self.note else "")

    def html(self) -> str:
        """The table as HTML, every cell, header, title and note escaped (model names, labels and
        sources come from model files a report's reader did not write)."""
        esc = lambda c: html.escape(str(c), quote=True)  # noqa: E731
        head = "".join(f"<th>{esc(h)}</th>" for h in self.headers)
        body = "".join("<tr>" + "".join(f"<td>{esc(c)}</td>" for c in r) + "</tr>" for r in self._cells())
        note = f"<p class='note'>{esc(self.note)}</p>" if self.note else ""
        return (f"<table><caption>{esc(self.title)}</caption><thead><tr>{head}</tr></thead><tbody>{body}</tbody>"
                f"</table>{note}")


def _legs(indices) -> str:
    return ",".join(str(i + 1) for i in indices)


def actuator_legend(model) -> str:
    """"" for a model whose legs have one actuator each (leg i is actuator i); else the names of the
    actuators that the numbered columns ("legs", "force legs") count: "actuators: 1 = arm 1 / joint 1, ..."."""
    if model.one_actuator_per_leg:
        return ""
    return "actuators: " + ", ".join(f"{i + 1} = {name}" for i, name in enumerate(model.actuator_names))


def unit_error_note(units, name: str = "", kinds=None, word: str = "legs") -> str:
    """What "per unit actuator error" means for a model with actuator ``units`` ('m' / 'rad' per
    actuator): "a unit actuator error is 1 m for the P actuators (legs 1-4)", or 1 rad for R
    actuators, both named for a mixed model; ``kinds`` (the joint letter per actuator, default P for
    m and R for rad) names helical ones ("R/H actuators"); ``word`` what the numbers count ("actuators" where a leg
    has several). Theta (Eq. 23) weights stay dimensionless."""
    units = tuple(units)
    kinds = tuple(kinds) if kinds is not None else tuple("P" if u == "m" else "R" for u in units)

    def label(u):
        return "/".join(sorted({k for k, x in zip(kinds, units) if x == u}, key="PRH".index))

    parts = [f"1 {u} for the {label(u)} actuators ({word} {_legs(i for i, x in enumerate(units) if x == u)})"
             for u in ("m", "rad") if u in units]
    return (f"{name}: " if name else "") + "a unit actuator error is " + " and ".join(parts)


#: How :func:`gain_units` spells the unit of a TCP error per unit actuator error, said once in a note.
LFNI_UNIT_NOTE = "'-': m per m of a P actuator's error; 'm/rad': per rad of an R actuator's; 'm/unit': per m or rad, mixed kinds"


def lfni_unit(model) -> str:
    """The unit of ``model``'s LFNI, GFNI and E(S) (a TCP error per unit actuator error), spelt as every
    table, sentence and figure of a report spells it (:func:`gain_units`): "-", "m/rad" or "m/unit"."""
    return gain_units([tuple(model.actuator_units)])[0]


def gain_units(unit_sets) -> tuple[str, str]:
    """(TCP, rotation) unit of an index per unit actuator error over models whose actuator unit sets are
    ``unit_sets``: ("-", "rad/m") for length actuators, ("m/rad", "-") for angle actuators, else
    ("m/unit", "rad/unit") with :func:`unit_error_note` saying which (:data:`LFNI_UNIT_NOTE`)."""
    kinds = set().union(*map(set, unit_sets)) if unit_sets else {"m"}
    if kinds == {"m"}:
        return "-", "rad/m"
    if kinds == {"rad"}:
        return "m/rad", "-"
    return "m/unit", "rad/unit"


def write_tables(tables: list[Table], out, stem: str) -> list:
    """Write each table as STEM[_k].csv and STEM[_k].md into directory ``out``; returns the paths."""
    from pathlib import Path

    from ..outputs import write_text

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    written = []
    for k, table in enumerate(tables):
        name = stem if len(tables) == 1 else f"{stem}_{k + 1}"
        for suffix, text in ((".csv", table.csv()), (".md", table.markdown())):
            write_text(out / f"{name}{suffix}", text, option="table")
            written.append(out / f"{name}{suffix}")
    return written


def reduction(a: float, b: float) -> float:
    """Reduction of b relative to a [%]."""
    return 100.0 * (a - b) / a if a else float("nan")


def workspace_table(summaries: dict, kind: str = "per_pose_rms") -> Table:
    """Table 3 form: min / mean / max of e_x, e_y, e_z, |e| [um] per model; with two models the
    reduction of the second against the first in %.

    kind : "per_pose_rms" (statistics over poses of the per-pose rms) or "raw_samples"
    (statistics over every raw sample |e_k|, |e|).
    """
    names = list(summaries)
    label = {"per_pose_rms": "per-pose rms over the draws", "raw_samples": "raw samples |e_k|, |e|",
             "predicted_rms": "linear prediction (Eq. 25) of the per-pose rms"}[kind]
    headers = ["statistic", "model"] + [f"{'|e|' if a == 'length' else 'e_' + a} [um]" for a in AXES]
    rows = []
    for stat in ("min", "mean", "max"):
        for name in names:
            s = summaries[name][kind][stat]
            rows.append([stat, name] + [s[a] * UM for a in AXES])
        if len(names) == 2 and not (kind == "raw_samples" and stat == "min"):  # raw minima are ~0: no ratio
            a, b = (summaries[n][kind][stat] for n in names)
            rows.append([stat, f"reduction {names[1]} vs {names[0]} [%]"] + [reduction(a[k], b[k]) for k in AXES])
    return Table(f"TCP error in the workspace (Table 3 form): {label}; lower is better", headers, rows,
                 note="A reduction > 0 %: the second model's error is smaller (better)." if len(names) == 2 else "")


TRAJECTORY_COLUMNS = [("rms_x", "E(rms e_x) [um]"), ("rms_y", "E(rms e_y) [um]"), ("rms_z", "E(rms e_z) [um]"),
                      ("mean_length", "mean |e| [um]"), ("rms_length", "E(rms |e|) [um]")]


def trajectory_table(rows: list[dict], title: str) -> Table:
    """Table 5 form: one row per strategy."""
    return Table(title, ["strategy"] + [h for _, h in TRAJECTORY_COLUMNS],
                 [[r["strategy"]] + [r[k] * UM for k, _ in TRAJECTORY_COLUMNS] for r in rows],
                 note="Errors in um, lower is better. mean |e|: the mean error length over all samples (the paper's "
                      "fourth column); E(rms |e|): the mean over runs of the rms length over time.")


def comparison_table(rows: dict, title: str) -> Table:
    """Table 4 form: model -> the chain-1 row of its trajectory table; reductions in %."""
    names = list(rows)
    out = [[n] + [rows[n][k] * UM for k, _ in TRAJECTORY_COLUMNS] for n in names]
    if len(names) == 2:
        a, b = (rows[n] for n in names)
        out.append([f"reduction {names[1]} vs {names[0]} [%]"] + [reduction(a[k], b[k]) for k, _ in TRAJECTORY_COLUMNS])
    return Table(title, ["manipulator"] + [h for _, h in TRAJECTORY_COLUMNS], out,
                 note="Errors in um, lower is better; a reduction > 0 %: the second manipulator's error is smaller.")


def control_table(cm, name: str, omit=()) -> Table:
    """Frequency of each chain attaining the minimum of E, EX, EY, EZ (Eq. 35).

    omit : criteria left out, e.g. ("EZ",) for a machine that cannot err along z (every chain would
    "attain" the identically zero EZ everywhere); see :func:`redkin.analysis.indices.error_directions`."""
    from ..analysis.control import CRITERIA
    from ..analysis.indices import force_label

    order = sorted(range(len(cm.force)), key=lambda k: cm.force[k])  # chain 1 first
    headers = ["criterion"] + [cm.label(k) for k in order] + ["S_c", "recommended", "tied samples"]
    rows = []
    for c in (c for c in CRITERIA if c not in omit):
        rows.append([c] + [int(cm.frequency[c][k]) for k in order]
                    + ["; ".join(force_label(f, cm.per_leg) for f in cm.choice_set(c)),
                       " / ".join(force_label(f, cm.per_leg) for f in cm.recommended(c)), cm.ties(c)])
    what = "each chain" if cm.per_leg else "each set of actuators"
    return Table(f"{name}: samples at which {what} in force control attains the minimum (Eq. 35), "
                 f"{int(cm.region.sum())} reachable samples", headers, rows,
                 note=(f"{', '.join(omit)} omitted: the platform cannot err in that direction." if omit else ""))


def redundancy_table(summaries: dict, units: dict | None = None) -> Table:
    """What redundancy buys, per model (issue #11): LFNI (the best hybrid counterpart, Eq. 26) beside the
    all-position estimate ||J_t J_b^+ Theta||_F, mean / min / max over the reachable samples, and their
    ratio. summaries : name -> :func:`redkin.analysis.indices.redundancy_summary`. A model with m = n gets its
    one line in the note (nothing to choose), not a row of equal numbers. units : optional name ->
    the model's actuator units (model.actuator_units; default: every actuator a length [m]); the
    headers carry the index unit and the note says what a unit actuator error is per model."""
    units = {name: tuple(units[name]) if units and name in units else None for name in summaries}
    per_model = {name: gain_units([u or ("m",)]) for name, u in units.items()
                 if summaries[name].get("redundant", True)}
    one = len(set(per_model.values())) <= 1  # one unit for every row: in the headers, else a column per row
    tcp, rot = next(iter(per_model.values())) if per_model and one else ("", "")
    brk = lambda u: f" [{u}]" if u else ""  # noqa: E731
    headers = ["model", "statistic", f"LFNI{brk(tcp)}", f"all-position{brk(tcp)}", "LFNI / all-position",
               f"all-position rotation{brk(rot)}"] + ([] if one else ["unit (TCP, rotation)"]) + ["samples"]
    rows, notes = [], []
    for name, s in summaries.items():
        if not s.get("redundant", True):
            notes.append(s.get("note") or f"{name}: m = n, nothing to choose")
            continue
        for stat in ("mean", "min", "max"):
            rows.append([name, stat, s["lfni"][stat], s["all_position"][stat], s["gain"][stat],
                         s["all_position_rotation"][stat]] + ([] if one else [", ".join(per_model[name])])
                        + [s["all_position"]["samples"]])
    per_unit = "; ".join(unit_error_note(u, name) for name, u in units.items() if u is not None)
    note = ("Every index here is a TCP (or rotation) error per unit actuator error: lower is better. LFNI / "
            "all-position > 1: all-position control is better at that statistic. "
            "All-position: every actuator in position control, errors reconciled by least squares (J_b^+); "
            "per unit actuator error" + (f" ({per_unit})" if per_unit else "") + ", over the reachable samples only. "
            + " ".join(notes)).strip()
    return Table("What redundancy buys: best hybrid counterpart (LFNI, lower is better) against all actuators in "
                 "position control",
                 headers, rows, note=note)


def mode_comparison_table(comparisons: dict, models: dict | None = None) -> Table:
    """Monte Carlo of the best hybrid mode against all-position control (redkin.analysis.mode_comparison.compare_modes),
    rms over every valid pose and draw [um, urad]; a reduction row per model in %. ``models``: name ->
    Manipulator, so that each error model lists only the bounds of the actuator kinds the model has."""
    headers = ["model", "mode", "rms |e| [um]", "predicted [um]", "rms |dtheta| [urad]", "predicted [urad]", "poses"]
    rows, notes = [], []
    for name, c in comparisons.items():
        for mode, r in c.rows.items():
            rows.append([name, mode, r["rms_length"] * UM, r["predicted_length"] * UM, r["rms_rotation"] * UM,
                         r["predicted_rotation"] * UM, int(c.poses.shape[0])])
        red = c.reduction_pct
        rows.append([name, "reduction all-position vs best hybrid [%]", red["rms_length"], red["predicted_length"],
                     red["rms_rotation"], red["predicted_rotation"], ""])
        if c.note:
            notes.append(c.note)
    errs = [f"{name} errors: {(c.error_model.describe(models[name]) if models and name in models else c.error_model.describe())}; seed {c.seed}."
            for name, c in comparisons.items()]
    return Table("TCP and orientation error: best hybrid mode (per pose the counterpart of least LFNI) against every "
                 "actuator in position control; rms [um, urad], lower is better", headers, rows,
                 note=" ".join(["Lower is better; a reduction > 0 %: all-position control is better. "
                                "Common poses and error draws for both modes; predicted: the linear maps "
                                "(LFNI, E_R; J_t J_b^+, J_w J_b^+) with each actuator's error standard deviation in "
                                "its unit (m or rad)."] + notes + errs))


def homogenised_table(rows: dict, length_note: str = "") -> Table:
    """Classical indices of J_b made unit-consistent (angles as arcs at a stated L) beside LFNI.
    rows : name -> {"lfni", "condition", "condition_raw", "manipulability", "sigma_min", "length"}."""
    headers = ["model", "LFNI [-]", "cond(J_b) raw", "cond(J_h)", "manipulability(J_h)", "sigma_min(J_h)", "L [m]"]
    return Table("Classical indices, unit-consistent (J_h = D_q J_b D_p^-1), beside LFNI: LFNI and cond lower is "
                 "better (cond 1 best), manipulability and sigma_min higher is better", headers,
                 [[n, r["lfni"], r["condition_raw"], r["condition"], r["manipulability"], r["sigma_min"], r["length"]]
                  for n, r in rows.items()], note=length_note)


def orientation_table(rows: dict, per: str = "unit") -> Table:
    """The orientation error E_R(S) of the best counterpart and the combined index, per model.
    rows : name -> {"E_R": {"mean", "min", "max"}, "combined": {"mean"}, "length"}; per : the actuator error's
    unit in the headers ("m" for the paper's P actuators, "unit" for mixed models)."""
    return Table(
        "Orientation error E_R(S) = ||J_w J_be(S)^-1 Theta||_F (best counterpart) and the combined index; lower is better",
        ["model", f"E_R mean [rad/{per}]", f"E_R min .. max [rad/{per}]", f"combined mean [m/{per}]", "L [m]"],
        [[n, o["E_R"]["mean"], value_range(o["E_R"]["min"], o["E_R"]["max"], decimals=2), o["combined"]["mean"], o["length"]]
         for n, o in rows.items()],
        note="Combined = sqrt(E^2 + (L E_R)^2) with L each model's characteristic length (column L: the platform "
             "radius max |A_i| where its legs give one, else half the diagonal of the workspace box's translations); "
             "over the reachable samples.")
