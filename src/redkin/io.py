"""Model files: a manipulator as a TOML file (SI units, radians); every field in docs/model-files.md.

Layout (see ``redkin/models/A.toml``, ``3-PRS-UPS.toml``)::

    name = "A"                       # required; A-Z a-z 0-9 . _ + - (it goes into file names)
    description = "..."; source = "..."   # the publication
    parameterisation = "z-beta-gamma"     # an explicit pattern, or instead:
    [motion]    pattern = "..." + reference = [...]  |  description = "xyz-RxRyRz" + independent + reference
    tool = [0, 0, 0.2]               # [m] platform frame
    theta = [1, 1, 1, 1]             # optional, Eq. (23), one positive weight per leg
    [design]    family / lambda / l0 (optional provenance)
    [workspace] lower / upper / step / window   (optional, pose units; the steps divide the box)
    [poses]     home = [...]         # named nominal poses
    [windows]   paper = { lower = [...], upper = [...] }   # named pose windows inside the box
    [trajectories] paper = { generator = "paper-eq33", window = "paper" }  |  NAME = { t = [...],
                poses = [[...], ...], interpolation = "linear" | "cubic", samples = 401 }
    [[legs]]    name, joints ("RPU"), base [m], platform [m], stroke [m] (0 < lo < hi),
                label, base_axes / platform_axes = [{frame, vector}],
                base_cone_max / platform_cone_max [rad] in (0, pi]
                -- or a chain: name, label, mode, range, platform, joints = [{type, point, axis(es),
                value, actuated, limits}, ...] base to platform (a passive leg has no actuated joint)

Every field is validated on loading, before any work: numbers must be numbers (never a
string or a boolean), of the right count and finite. An error is one :class:`ModelFileError`
line naming the file and the field path, legs and list entries counted from 1, e.g.
``A.toml: legs[2].base: expected 3 numbers [m], got [false, true, false]``.
"""

from __future__ import annotations

import copy
import math
import os
import re
import stat
import tomllib
from importlib import resources
from pathlib import Path

import numpy as np

from .errors import InputError
from .chains import Chain, DerivedMotion
from .chains.joints import Cylindrical, Prismatic, Revolute, Rigid, Spherical, Universal
from .model import ChainLeg, JointAxis, Leg, Manipulator, ModelError, WorkspaceSettings, numbers, show
from .model.pose import DESCRIPTIONS, PARAMETERISATIONS, DerivedPose
from .analysis.workspace import PoseGrid

TOP_KEYS = ("name", "description", "source", "parameterisation", "motion", "tool", "theta", "design", "workspace", "poses", "windows", "trajectories", "legs")
LEG_KEYS = ("name", "label", "joints", "base", "platform", "stroke", "base_axes", "platform_axes", "base_cone_max", "platform_cone_max")
CHAIN_LEG_KEYS = ("name", "label", "mode", "range", "platform", "joints")
JOINT_KEYS = {
    "R": ("type", "point", "axis", "value", "actuated", "limits"),
    "P": ("type", "axis", "value", "actuated", "limits"),
    "U": ("type", "point", "axes", "value", "limits"),
    "S": ("type", "point", "axes", "value", "limits"),
    "C": ("type", "point", "axis", "value", "limits"),
    "rigid": ("type",),
}
MOTION_KEYS = ("pattern", "reference", "description", "independent")
LEG_REQUIRED = ("joints", "base", "platform", "stroke")
WORKSPACE_KEYS = ("lower", "upper", "step", "window")
WINDOW_KEYS = ("lower", "upper")
AXIS_KEYS = ("frame", "vector")
#: Bounds on the work a model file can cause, checked before the work (docs/model-files.md, "Limits"):
#: the file's size (before reading it), the parts of one dotted key (before parsing: tomllib's time
#: grows with the square of a key's parts, 43 s for one key of 40 000), then on the parsed tables the
#: keys, the nesting, the legs and the joints of a leg (a shipped model: <= 8 KB, 166 keys, depth 7,
#: 8 legs, 3 joints per leg).
MAX_FILE_BYTES = 1024**2
MAX_KEY_PARTS = 8
MAX_KEYS = 10_000
MAX_DEPTH = 16
MAX_LEGS = 64
MAX_JOINTS = 32
#: C(m, n) counterparts of m actuated legs and n coordinates (64 legs, n = 3: 41 664, a GFNI in
#: seconds; 64 legs, n = 6: 75 million, an LFNI at one pose did not end in minutes).
MAX_COUNTERPARTS = 100_000
_BARE_OR_QUOTED = r"""(?:[A-Za-z0-9_-]++|"[^"\n]*+"|'[^'\n]*+')"""  # possessive: linear time
_TABLE_HEADER = re.compile(rf"^[ \t]*+\[\[?+[ \t]*+{_BARE_OR_QUOTED}(?:[ \t]*+\.[ \t]*+{_BARE_OR_QUOTED})*+[ \t]*+\]", re.M)
#: a key of more than MAX_KEY_PARTS parts where TOML reads a key: before '=' at a line's start or after
#: '{' / ',' of an inline table, or in a table header (searched in the text with strings and comments masked)
_LONG_DOTTED_KEY = re.compile(
    rf"(?:^|[{{,])[ \t]*+(?P<key>{_BARE_OR_QUOTED}(?:[ \t]*+\.[ \t]*+{_BARE_OR_QUOTED}){{{MAX_KEY_PARTS},}}+)(?=[ \t]*+=)"
    rf"|^[ \t]*+\[\[?+[ \t]*+(?P<header>{_BARE_OR_QUOTED}(?:[ \t]*+\.[ \t]*+{_BARE_OR_QUOTED}){{{MAX_KEY_PARTS},}}+)", re.M)
#: a string or a comment; every alternative ends without failing (an unclosed string runs to the end of
#: its line, a multi-line one to the end of the text), so that one pass is linear in the text's length
_STRING_OR_COMMENT = re.compile(
    r'"""(?:[^"\\]|\\(?s:.)?|"(?!""))*+(?:"""|\Z)'
    r"|'''(?:[^']|'(?!''))*+(?:'''|\Z)"
    r'|"(?:[^"\\\n]|\\.)*+"?'
    r"|'[^'\n]*+'?"
    r"|#[^\n]*+")
_NOT_NEWLINE = re.compile(r"[^\n]")


def _mask_token(match) -> str:
    """A string or a comment with its contents replaced by '_' (its quotes and newlines kept)."""
    t = match.group()
    if t[0] == "#":
        return "#" + "_" * (len(t) - 1)
    q = 3 if t.startswith(('"""', "'''")) else 1
    close = q if len(t) >= 2 * q and t.endswith(t[:q]) else 0
    inner = t[q:len(t) - close]
    return t[:q] + (_NOT_NEWLINE.sub("_", inner) if q == 3 else "_" * len(inner)) + t[len(t) - close:]


def _masked(text: str) -> str:
    """``text`` of the same length with the contents of its strings and comments replaced by '_'
    (newlines kept): a key pattern then sees only keys, a quoted key stays one quoted part.
    One linear pass (an unclosed multi-line string masks the rest of the text; tomllib refuses it)."""
    return _STRING_OR_COMMENT.sub(_mask_token, text)


class ModelFileError(InputError):
    """A model file that cannot be read; the message names the file and the field."""


def shipped_models() -> list[str]:
    """Names of the models bundled with redkin (``A``, ``B``, ...)."""
    return sorted(p.name[:-5] for p in resources.files("redkin.models").iterdir() if p.name.endswith(".toml"))


def load_model(name_or_path: str | os.PathLike) -> Manipulator:
    """A shipped model by name (``"A"``, ``"B"``) or a model file by path.

    Raises :class:`ModelFileError` (a ``ValueError``) naming the file and the field for anything
    that is not a valid model file (missing, a directory, unreadable, not UTF-8 TOML, bad field).
    """
    choices = ", ".join(shipped_models())
    if isinstance(name_or_path, os.PathLike):
        name_or_path = os.fspath(name_or_path)
    if not isinstance(name_or_path, str):
        raise ModelFileError(f"model: expected a shipped model name ({choices}) or a file path, got {show(name_or_path)}")
    text = name_or_path
    if not text.strip():
        raise ModelFileError(f"model: expected a shipped model name ({choices}) or a file path, got an empty name")
    if text in shipped_models():
        resource = resources.files("redkin.models") / f"{text}.toml"
        return model_from_toml(resource.read_text(encoding="utf-8"), origin=f"shipped model {text}")
    data = read_model_bytes(text, choices)
    try:
        body = data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise ModelFileError(f"{text}: not a UTF-8 text file (byte {exc.start}); a model file is TOML text") from None
    return model_from_toml(body, origin=text)


def _file_kind(mode: int) -> str:
    kinds = ((stat.S_ISDIR, "a directory"), (stat.S_ISFIFO, "a FIFO (named pipe)"), (stat.S_ISCHR, "a character device"),
             (stat.S_ISBLK, "a block device"), (stat.S_ISSOCK, "a socket"))
    return next((name for test, name in kinds if test(mode)), "not a regular file")


def read_model_bytes(text: str, choices: str = "") -> bytes:
    """The bytes of the model file at path ``text``: a regular file of at most :data:`MAX_FILE_BYTES`.

    Anything else (missing, a directory, a FIFO, a device such as /dev/zero, too large) is refused
    with one ModelFileError line before any byte is read; the file is opened without blocking (a
    FIFO with no writer) and checked again on the open descriptor (a file swapped after the check)."""
    def refuse_kind(mode):
        kind = _file_kind(mode)
        raise ModelFileError(f"model: {text!r} is {kind}, not a model file")

    try:
        st = os.stat(text)
    except (OSError, ValueError):  # missing, embedded NUL, name too long, ...
        raise ModelFileError(f"model: {text!r} is neither a shipped model ({choices}) nor a file") from None
    if not stat.S_ISREG(st.st_mode):
        refuse_kind(st.st_mode)
    try:
        fd = os.open(text, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_CLOEXEC", 0))
    except OSError as exc:
        raise ModelFileError(f"{text}: cannot read the model file: {exc.strerror or exc}") from None
    with os.fdopen(fd, "rb") as fh:
        st = os.fstat(fh.fileno())
        if not stat.S_ISREG(st.st_mode):
            refuse_kind(st.st_mode)
        if st.st_size > MAX_FILE_BYTES:
            raise ModelFileError(f"{text}: {st.st_size} bytes: a model file is at most {MAX_FILE_BYTES} bytes (1 MiB)")
        try:
            data = fh.read(MAX_FILE_BYTES + 1)
        except OSError as exc:
            raise ModelFileError(f"{text}: cannot read the model file: {exc.strerror or exc}") from None
    if len(data) > MAX_FILE_BYTES:  # grew after the check
        raise ModelFileError(f"{text}: more than {MAX_FILE_BYTES} bytes: a model file is at most {MAX_FILE_BYTES} bytes (1 MiB)")
    return data


def check_text_bounds(text: str, origin: str) -> None:
    """Refuse, before parsing, a text longer than :data:`MAX_FILE_BYTES` characters, with a dotted
    key of more than :data:`MAX_KEY_PARTS` parts (a quoted part is one part; strings and comments
    are masked first) or more than :data:`MAX_KEYS` table headers. Linear time (possessive patterns)."""
    if len(text) > MAX_FILE_BYTES:
        raise ModelFileError(f"{origin}: {len(text)} characters: a model file is at most {MAX_FILE_BYTES} (1 MiB)")
    masked = _masked(text)
    match = _LONG_DOTTED_KEY.search(masked)
    if match is not None:
        start, end = match.span(match.lastgroup)
        line = text.count("\n", 0, start) + 1
        raise ModelFileError(f"{origin}: line {line}: a dotted key of more than {MAX_KEY_PARTS} parts "
                             f"({show(text[start:end], 40)}): at most {MAX_KEY_PARTS} in a model file")
    headers = sum(1 for _ in _TABLE_HEADER.finditer(masked))  # tomllib spends ~70 us on each (8 parts)
    if headers > MAX_KEYS:
        raise ModelFileError(f"{origin}: {headers} table headers: at most {MAX_KEYS} in a model file")


def check_document_bounds(doc: dict, origin: str) -> None:
    """Refuse a parsed model file with more than :data:`MAX_KEYS` table keys, nested deeper than
    :data:`MAX_DEPTH` tables and arrays, more than :data:`MAX_LEGS` legs or a leg of more than
    :data:`MAX_JOINTS` joints: one line naming the limit, before any leg is built."""
    keys, stack = 0, [(doc, 1)]
    while stack:  # iterative: a deep document must not exhaust the recursion limit
        value, depth = stack.pop()
        if depth > MAX_DEPTH:
            raise ModelFileError(f"{origin}: tables and arrays nested more than {MAX_DEPTH} deep: at most {MAX_DEPTH} in a model file")
        if isinstance(value, dict):
            keys += len(value)
            if keys > MAX_KEYS:
                raise ModelFileError(f"{origin}: more than {MAX_KEYS} keys: at most {MAX_KEYS} in a model file")
            stack.extend((v, depth + 1) for v in value.values() if isinstance(v, (dict, list)))
        else:
            stack.extend((v, depth + 1) for v in value if isinstance(v, (dict, list)))
    legs = doc.get("legs")
    if isinstance(legs, list):
        if len(legs) > MAX_LEGS:
            raise ModelFileError(f"{origin}: legs: {len(legs)} legs: at most {MAX_LEGS} in a model file")
        for i, leg in enumerate(legs, start=1):
            joints = leg.get("joints") if isinstance(leg, dict) else None
            if isinstance(joints, (list, str)) and len(joints) > MAX_JOINTS:
                raise ModelFileError(f"{origin}: legs[{i}].joints: {len(joints)} joints: at most {MAX_JOINTS} in a leg")


def _check_counterparts(m: int, n: int, origin: str) -> None:
    """Refuse m actuated legs whose C(m, n) counterparts (the n-leg subsets LFNI minimises over, Eq. 26)
    exceed :data:`MAX_COUNTERPARTS`: every index at every pose visits each one."""
    count = math.comb(m, n) if 0 <= n <= m else 0
    if count > MAX_COUNTERPARTS:
        raise ModelFileError(f"{origin}: legs: {m} actuated legs for n = {n} pose coordinates give {count} counterparts "
                             f"(n-leg subsets, Eq. 26): at most {MAX_COUNTERPARTS} in a model file")


def _key(k) -> str:
    """A table key as it may appear in a field path (quoted when it is not a plain name)."""
    return k if isinstance(k, str) and re.fullmatch(r"[A-Za-z0-9_+.-]{1,64}", k) else show(k, 40)


def _fail(origin: str, field: str, detail: str):
    raise ModelFileError(f"{origin}: {field}: {detail}")


def _require(table: dict, key: str, origin: str, where: str):
    if key not in table:
        _fail(origin, where, f"missing required field '{key}'")
    return table[key]


def _table(value, origin: str, where: str, expected: str) -> dict:
    if not isinstance(value, dict):
        _fail(origin, where, f"expected {expected}, got {show(value)}")
    return value


def _unknown(table: dict, allowed, origin: str, where: str):
    extra = sorted((k for k in table if k not in allowed), key=str)
    if extra:
        _fail(origin, where, f"unknown field(s) {extra}; allowed: {list(allowed)}")


def _relabel(origin: str, prefix: str, exc: ModelError):
    """A ModelError of a part (leg, axis) as a file error at ``prefix.field``."""
    raise ModelFileError(f"{origin}: {prefix}.{exc.field}: {exc.detail}") from None


def _axes(value, origin: str, where: str) -> tuple[JointAxis, ...]:
    form = "a list of {frame = 'base'|'platform', vector = [x, y, z]}"
    if not isinstance(value, list):
        _fail(origin, where, f"expected {form}, got {show(value)}")
    out = []
    for k, axis in enumerate(value, start=1):
        at = f"{where}[{k}]"
        _table(axis, origin, at, "{frame = 'base'|'platform', vector = [x, y, z]}")
        _unknown(axis, AXIS_KEYS, origin, at)
        for key in AXIS_KEYS:
            _require(axis, key, origin, at)
        try:
            out.append(JointAxis(axis["frame"], axis["vector"]))
        except ModelError as exc:
            _relabel(origin, at, exc)
    return tuple(out)


def _leg(doc, i: int, origin: str) -> Leg:
    where = f"legs[{i}]"
    _table(doc, origin, where, "a [[legs]] table")
    _unknown(doc, LEG_KEYS, origin, where)
    for key in LEG_REQUIRED:
        _require(doc, key, origin, where)
    axes = {side: _axes(doc.get(side, []), origin, f"{where}.{side}") for side in ("base_axes", "platform_axes")}
    try:
        return Leg(
            name=doc.get("name", f"chain {i}"),
            joints=doc["joints"],
            base_point=doc["base"],
            platform_point=doc["platform"],
            stroke=doc["stroke"],
            label=doc.get("label"),
            base_cone_max=doc.get("base_cone_max"),
            platform_cone_max=doc.get("platform_cone_max"),
            **axes,
        )
    except ModelError as exc:
        _relabel(origin, where, exc)


def _joint(doc, origin: str, where: str):
    """One joint table -> (Joint, values (k,), actuated bool, limits (k, 2) or None)."""
    _table(doc, origin, where, "a joint table {type = 'R'|'P'|'U'|'S'|'C'|'rigid', ...}")
    kind = _require(doc, "type", origin, where)
    if not isinstance(kind, str) or kind not in JOINT_KEYS:
        _fail(origin, f"{where}.type", f"unknown joint type {show(kind)}; expected one of {list(JOINT_KEYS)}")
    if "actuated" in doc and kind not in ("R", "P"):
        _fail(origin, f"{where}.actuated", f"only an R or a P joint can be actuated, not a {'rigid link' if kind == 'rigid' else kind}")
    _unknown(doc, JOINT_KEYS[kind], origin, where)
    for key in ("axis",):  # a zero direction, named here rather than by the joint type
        if key in doc:
            try:
                v = numbers(doc[key], key, (3,), "3 numbers (a direction)")
            except ModelError as exc:
                _fail(origin, f"{where}.{key}", exc.detail)
            if not np.linalg.norm(v) > 0:
                _fail(origin, f"{where}.{key}", f"expected a non-zero direction, got {show(doc[key])}")
    try:
        if kind == "R":
            joint = Revolute(numbers(_require(doc, "point", origin, where), "point", (3,), "3 numbers [m]"),
                             numbers(_require(doc, "axis", origin, where), "axis", (3,), "3 numbers (a direction)"))
        elif kind == "P":
            joint = Prismatic(numbers(_require(doc, "axis", origin, where), "axis", (3,), "3 numbers (a direction)"))
        elif kind == "C":
            joint = Cylindrical(numbers(_require(doc, "point", origin, where), "point", (3,), "3 numbers [m]"),
                                numbers(_require(doc, "axis", origin, where), "axis", (3,), "3 numbers (a direction)"))
        elif kind == "U":
            joint = Universal(numbers(_require(doc, "point", origin, where), "point", (3,), "3 numbers [m]"),
                              tuple(numbers(_require(doc, "axes", origin, where), "axes", (2, 3), "2 directions [[x, y, z], [x, y, z]]")))
        elif kind == "S":
            point = numbers(_require(doc, "point", origin, where), "point", (3,), "3 numbers [m]")
            joint = Spherical(point, tuple(numbers(doc["axes"], "axes", (3, 3), "3 directions"))) if "axes" in doc else Spherical(point)
        else:
            joint = Rigid()
        k = joint.n_coords
        if "value" in doc:
            shape = () if k == 1 else (k,)
            values = numbers(doc["value"], "value", shape, "a number [m or rad]" if k == 1 else f"{k} numbers [m or rad]").reshape(k)
        else:
            values = np.zeros(k)
        limits = None
        if "limits" in doc:
            lim = doc["limits"]
            arr = np.array(lim, dtype=float) if isinstance(lim, list) and all(isinstance(x, (int, float, list)) and not isinstance(x, bool) for x in lim) else None
            if arr is not None and k == 1 and arr.shape == (2,):
                arr = arr[None]
            if arr is None or arr.shape != (k, 2) or np.isnan(arr).any() or not (arr[:, 0] <= arr[:, 1]).all():
                raise ModelError("limits", f"expected [lo, hi] per coordinate ({k}) with lo <= hi [m or rad], got {show(lim)}")
            limits = arr
        actuated = doc.get("actuated", False)
        if not isinstance(actuated, bool):
            raise ModelError("actuated", f"expected true or false, got {show(actuated)}")
    except ModelError as exc:
        _fail(origin, f"{where}.{exc.field}", exc.detail)
    except InputError as exc:  # inconsistent axes (zero, parallel, coplanar) from the joint types
        _fail(origin, where, str(exc).split(": ", 1)[-1] if ": " in str(exc) else str(exc))
    return joint, values, actuated, limits


def _chain_leg(doc, i: int, origin: str, home) -> ChainLeg:
    """A [[legs]] table whose ``joints`` is a list of joint tables (base to platform)."""
    where = f"legs[{i}]"
    _unknown(doc, CHAIN_LEG_KEYS, origin, where)
    name = doc.get("name", f"leg {i}")
    joints_doc = doc["joints"]
    if not joints_doc:
        _fail(origin, f"{where}.joints", "expected one or more joint tables from the base to the platform")
    parts = [_joint(j, origin, f"{where}.joints[{k}]") for k, j in enumerate(joints_doc, start=1)]
    joints = tuple(p[0] for p in parts)
    actuated = [k for k, p in enumerate(parts) if p[2]]
    if len(actuated) > 1:
        _fail(origin, f"{where}.joints", f"expected at most one actuated joint, got {len(actuated)} (joints {[k + 1 for k in actuated]})")
    offsets = np.cumsum([0] + [j.n_coords for j in joints])
    coord = int(offsets[actuated[0]]) if actuated else None
    home_R, home_r = home
    last = joints[-1]
    if last.letter != "-":
        point = getattr(last, "point", None)
        if point is None:
            _fail(origin, f"{where}.joints", "the chain does not reach the platform: it ends with a P joint; "
                  "end it with {type = 'rigid'} (the platform fixed to the slider) or a joint at the platform point")
        if "platform" not in doc:
            _fail(origin, where, "missing required field 'platform' (the platform point [m], platform frame, where the "
                  "last joint sits), or end the chain with {type = 'rigid'}")
        try:
            A = numbers(doc["platform"], "platform", (3,), "3 numbers [m]")
        except ModelError as exc:
            _fail(origin, f"{where}.platform", exc.detail)
        a0 = home_r + home_R @ A
        gap = float(np.linalg.norm(a0 - point))
        if gap > 1e-9:
            _fail(origin, f"{where}.joints", f"the chain does not reach the platform: its last joint at {show(point.tolist())} "
                  f"is {gap:.6g} m from the platform point {show(a0.tolist())} at the reference configuration")
    limits = None
    if any(p[3] is not None for p in parts):
        limits = np.concatenate([p[3] if p[3] is not None else np.tile([-np.inf, np.inf], (j.n_coords, 1))
                                 for p, j in zip(parts, joints)], axis=0)
    try:
        chain = Chain(joints, home_R, home_r, name=name if isinstance(name, str) else "leg", actuated=coord,
                      home_values=np.concatenate([p[1] for p in parts]))
        return ChainLeg(name, chain, doc.get("range"), limits, doc.get("mode"), doc.get("label"))
    except ModelError as exc:
        _relabel(origin, where, exc)
    except InputError as exc:
        _fail(origin, f"{where}.joints", str(exc))


def _accelerated(leg, parameterisation, reference, doc, origin: str, i: int):
    """A chain leg X-P-Y actuated by its P along the line of the joint centres, under an explicit pattern and
    without joint limits or a named mode, as the distance :class:`Leg` it is (today's kernels, every number
    unchanged); its axes' frames (base or platform) read off the leg's IK on the motion. Else the chain leg."""
    from .model.forms import axis_frames

    if not isinstance(leg, ChainLeg) or not leg.actuated or leg.mode is not None:
        return leg
    from .chains.closed_forms import DistanceIK

    if not isinstance(leg.chain.closed_form, DistanceIK):
        return leg
    poses = [np.asarray(reference, float)]
    for key in ("poses",):
        for v in (doc.get(key) or {}).values() if isinstance(doc.get(key), dict) else ():
            try:
                poses.append(numbers(v, key, (parameterisation.n,), "pose"))
            except ModelError:
                pass
    ws = doc.get("workspace")
    if isinstance(ws, dict):
        try:
            lo = numbers(ws.get("lower"), "lower", (parameterisation.n,), "pose")
            hi = numbers(ws.get("upper"), "upper", (parameterisation.n,), "pose")
            poses += [lo + 0.3 * (hi - lo), lo + 0.8 * (hi - lo)]
        except ModelError:
            pass
    frames = axis_frames(leg, parameterisation, np.array(poses))
    try:
        return leg.distance_form(frames) or leg if frames is not None else leg
    except ModelError as exc:
        _relabel(origin, f"legs[{i}]", exc)


def _motion(doc, origin: str):
    """[motion] -> ('pattern', parameterisation, reference or None) or ('derived', description, independent, reference)."""
    _table(doc, origin, "motion", "a table: { pattern = '...', reference = [...] } or "
           "{ description = 'xyz-RxRyRz', independent = [...], reference = [6 numbers] }")
    _unknown(doc, MOTION_KEYS, origin, "motion")
    if "pattern" in doc:
        if "description" in doc or "independent" in doc:
            _fail(origin, "motion", "give either pattern (an explicit motion) or description + independent (a derived one), not both")
        pat = doc["pattern"]
        if not isinstance(pat, str) or pat not in PARAMETERISATIONS:
            _fail(origin, "motion.pattern", f"unknown name {show(pat)}; expected one of {sorted(PARAMETERISATIONS)}")
        par = PARAMETERISATIONS[pat]()
        ref = doc.get("reference")
        return par, ref
    desc = _require(doc, "description", origin, "motion")
    if not isinstance(desc, str) or desc not in DESCRIPTIONS:
        _fail(origin, "motion.description", f"unknown pose description {show(desc)}; expected one of {sorted(DESCRIPTIONS)}")
    description = DESCRIPTIONS[desc]()
    ind = _require(doc, "independent", origin, "motion")
    names = description.coordinates
    if not isinstance(ind, list) or not 1 <= len(ind) <= 6 or not all(isinstance(c, str) and c in names for c in ind) or len(set(ind)) != len(ind):
        _fail(origin, "motion.independent", f"expected 1 to 6 distinct names of {list(names)}, got {show(ind)}")
    try:
        ref = numbers(_require(doc, "reference", origin, "motion"), "reference", (6,), f"6 numbers {list(names)}")
    except ModelError as exc:
        _fail(origin, "motion.reference", exc.detail)
    return (description, tuple(ind)), ref


def _workspace(doc, origin: str) -> WorkspaceSettings:
    _table(doc, origin, "workspace", "a table with " + ", ".join(WORKSPACE_KEYS))
    _unknown(doc, WORKSPACE_KEYS, origin, "workspace")
    return WorkspaceSettings(**{k: _require(doc, k, origin, "workspace") for k in WORKSPACE_KEYS})


def _windows(doc, origin: str) -> dict:
    _table(doc, origin, "windows", "a table of name = { lower = [...], upper = [...] }")
    out = {}
    for key, w in doc.items():
        at = f"windows.{_key(key)}"
        _table(w, origin, at, "{ lower = [...], upper = [...] }")
        _unknown(w, WINDOW_KEYS, origin, at)
        out[key] = tuple(_require(w, k, origin, at) for k in WINDOW_KEYS)
    return out


def _trajectories(doc, origin: str) -> dict:
    _table(doc, origin, "trajectories", "a table of name = { generator = ... } or { t = [...], poses = [[...], ...] }")
    for key, w in doc.items():
        _table(w, origin, f"trajectories.{_key(key)}", "{ generator = ..., window = ... } or { t = [...], poses = [[...], ...] }")
    return dict(doc)


def _check_grid(ws: WorkspaceSettings, origin: str):
    """The workspace grid rule of :class:`redkin.analysis.workspace.PoseGrid` (steps divide the box and
    the window, 0 a sample where the box straddles it), applied at load time."""
    try:
        PoseGrid.from_settings(ws)
    except ValueError as exc:
        _fail(origin, "workspace.step", str(exc))
    try:
        PoseGrid.from_settings(ws).window_samples(ws.window)
    except ValueError as exc:
        _fail(origin, "workspace.window", str(exc))


def model_from_toml(text: str, origin: str = "<string>") -> Manipulator:
    """Parse a model file's text; errors name ``origin`` and the field."""
    if not isinstance(text, str):
        raise ModelFileError(f"{origin}: expected the TOML text of a model file, got {show(text)}")
    check_text_bounds(text, origin)
    try:
        doc = tomllib.loads(text)
    except (tomllib.TOMLDecodeError, ValueError) as exc:  # ValueError: an integer of > 4300 digits
        raise ModelFileError(f"{origin}: not valid TOML: {exc}") from None
    except RecursionError:
        raise ModelFileError(f"{origin}: not valid TOML: arrays or tables nested too deeply") from None
    return model_from_dict(doc, origin)


def model_from_dict(doc: dict, origin: str = "<dict>") -> Manipulator:
    """Build a model from the parsed TOML structure; errors name ``origin`` and the field path."""
    if not isinstance(doc, dict):
        raise ModelFileError(f"{origin}: expected a table of model fields, got {show(doc)}")
    check_document_bounds(doc, origin)
    _unknown(doc, TOP_KEYS, origin, "model")
    name = _require(doc, "name", origin, "model")
    legs_doc = _require(doc, "legs", origin, "model")
    if not isinstance(legs_doc, list) or not legs_doc:
        _fail(origin, "legs", f"expected one or more [[legs]] tables, got {show(legs_doc)}")
    reference = None
    derived = None
    if "motion" in doc:
        if "parameterisation" in doc:
            _fail(origin, "motion", "give either parameterisation (the old name of an explicit pattern) or [motion], not both")
        par, reference = _motion(doc["motion"], origin)
        if isinstance(par, tuple):
            derived, reference = par, reference
            r, R, _, _ = derived[0].frames(reference)
            home = (R, r)
        else:
            parameterisation = par
    else:
        name_ = doc.get("parameterisation", "z-beta-gamma")
        if not isinstance(name_, str) or name_ not in PARAMETERISATIONS:
            _fail(origin, "parameterisation", f"unknown name {show(name_)}; expected one of {sorted(PARAMETERISATIONS)}")
        parameterisation = PARAMETERISATIONS[name_]()
    if derived is None:
        if reference is not None:
            try:
                ref = numbers(reference, "reference", (parameterisation.n,), f"{parameterisation.n} numbers ({parameterisation.describe()})")
            except ModelError as exc:
                _fail(origin, "motion.reference", exc.detail)
            r, R, _, _ = parameterisation.frames(ref)
            home = (R, r)
        else:
            home = None
    legs_all = []
    for i, leg in enumerate(legs_doc, start=1):
        joints = leg.get("joints") if isinstance(leg, dict) else None
        if isinstance(joints, list) and joints and all(isinstance(j, dict) for j in joints):  # a chain of joint tables
            if home is None:
                _fail(origin, "motion.reference", "chain legs need the pose of their reference configuration: "
                      "[motion] pattern = '...', reference = [...]")
            legs_all.append(_chain_leg(leg, i, origin, home))
        else:
            legs_all.append(_leg(leg, i, origin))
    if derived is None and home is not None:
        legs_all = [_accelerated(leg, parameterisation, reference, doc, origin, i) for i, leg in enumerate(legs_all, start=1)]
    legs = tuple(leg for leg in legs_all if not (isinstance(leg, ChainLeg) and not leg.actuated))
    passive = tuple(leg for leg in legs_all if isinstance(leg, ChainLeg) and not leg.actuated)
    if derived is not None:
        R0, r0 = home
        try:
            chains = [leg.chain if isinstance(leg, ChainLeg) else leg.to_chain(R0, r0) for leg in legs_all]
            constraining = tuple(c for c in chains if c.n_coords < 6)
            if not constraining and len(derived[1]) < 6:
                _fail(origin, "motion", f"no leg constrains the platform (every leg has 6 or more joint coordinates), so it has "
                      f"6 DOF, not the {len(derived[1])} independent coordinates named: add the constraining legs, or use "
                      "pattern = 'xyz-fixed-angles'")
            parameterisation = DerivedPose(DerivedMotion(derived[0], derived[1], constraining, reference))
        except ModelFileError:
            raise
        except InputError as exc:
            _fail(origin, "motion", str(exc).removeprefix("motion: "))
        reference = None
    _check_counterparts(len(legs), parameterisation.n, origin)
    try:
        workspace = _workspace(doc["workspace"], origin) if "workspace" in doc else None
        model = Manipulator(
            name=name,
            legs=legs,
            passive_legs=passive,
            reference=reference,
            parameterisation=parameterisation,
            tool=doc.get("tool", [0.0, 0.0, 0.0]),
            theta=doc.get("theta"),
            workspace=workspace,
            poses=_table(doc.get("poses", {}), origin, "poses", "a table of name = [pose coordinates]"),
            windows=_windows(doc.get("windows", {}), origin),
            trajectories=_trajectories(doc.get("trajectories", {}), origin),
            description=doc.get("description", ""),
            source=doc.get("source", ""),
            design=_table(doc.get("design", {}), origin, "design", "a table with family, lambda, l0"),
        )
    except ModelError as exc:
        field = exc.field
        if exc.owner.startswith("leg ") and not field.startswith("legs["):  # a field of one leg: name the leg
            names = [leg.name for leg in legs_all]
            leg_name = exc.owner[5:-1]
            if leg_name in names:
                field = f"legs[{names.index(leg_name) + 1}].{field}"
        raise ModelFileError(f"{origin}: {field}: {exc.detail}") from None
    if model.workspace is not None:
        _check_grid(model.workspace, origin)
    return model


# ---------------------------------------------------------------- the writer


def _list(a) -> list:
    return np.asarray(a, dtype=float).tolist()


def model_to_dict(model: Manipulator, legs_as: str = "auto") -> dict:
    """The TOML structure of a model (inverse of :func:`model_from_dict`: every field is kept).

    legs_as : "auto" writes a distance :class:`Leg` as a joint chain when the model states its reference
        pose (``model.reference``), else in the three-letter form; "distance" writes the three-letter form
        and the pattern's name as ``parameterisation`` (the reference pose is dropped).
    """
    if legs_as not in ("auto", "distance"):
        raise InputError(f"legs_as: expected 'auto' or 'distance', got {legs_as!r}")
    if legs_as == "distance":
        if any(isinstance(leg, ChainLeg) for leg in model.legs) or model.passive_legs or isinstance(model.parameterisation, DerivedPose):
            raise InputError("legs_as: 'distance' needs a model of distance legs with an explicit pattern")
        model = model.replace(reference=None)
    doc: dict = {"name": model.name}
    if model.description:
        doc["description"] = model.description
    if model.source:
        doc["source"] = model.source
    par = model.parameterisation
    if isinstance(par, DerivedPose):
        doc["motion"] = {"description": par.description_name, "independent": list(par.coordinates), "reference": _list(par.motion.reference)}
    elif model.reference is not None:
        doc["motion"] = {"pattern": par.name, "reference": _list(model.reference)}
    else:
        doc["parameterisation"] = par.name
    doc["tool"] = _list(model.tool)
    doc["theta"] = _list(model.theta)
    if model.design:
        doc["design"] = {k: list(v) if isinstance(v, tuple) else v for k, v in model.design.items()}
    if model.workspace is not None:
        ws = model.workspace
        doc["workspace"] = {k: _list(getattr(ws, k)) for k in WORKSPACE_KEYS}
    if model.poses:
        doc["poses"] = {k: _list(v) for k, v in model.poses.items()}
    if model.windows:
        doc["windows"] = {k: {"lower": _list(lo), "upper": _list(hi)} for k, (lo, hi) in model.windows.items()}
    if model.trajectories:
        doc["trajectories"] = {k: spec.to_dict() for k, spec in model.trajectories.items()}
    legs = []
    as_chains = model.reference is not None and all(isinstance(leg, ChainLeg) or leg.has_axes for leg in model.legs)
    R0, r0 = model.reference_frame() if as_chains else (None, None)
    for leg in model.legs + model.passive_legs:
        if isinstance(leg, ChainLeg):
            legs.append(_chain_leg_dict(leg))
            continue
        if as_chains and leg.base_cone_max is None and leg.platform_cone_max is None:  # cone limits: the 3-letter form
            chain = leg.to_chain(R0, r0)
            legs.append(_chain_leg_dict(ChainLeg(leg.name, chain, leg.stroke, label=leg.label)))
            continue
        entry = {"name": leg.name}
        if leg.label:
            entry["label"] = leg.label
        entry.update(joints=leg.joints, base=_list(leg.base_point), platform=_list(leg.platform_point), stroke=_list(leg.stroke))
        for side in ("base_axes", "platform_axes"):
            axes = getattr(leg, side)
            if axes:
                entry[side] = [{"frame": ax.frame, "vector": _list(ax.vector)} for ax in axes]
        for lim in ("base_cone_max", "platform_cone_max"):
            if getattr(leg, lim) is not None:
                entry[lim] = float(getattr(leg, lim))
        legs.append(entry)
    doc["legs"] = legs
    return doc


def _chain_leg_dict(leg: ChainLeg) -> dict:
    """A chain leg's table: name, label, mode, range, platform point, joints base to platform."""
    chain = leg.chain
    entry = {"name": leg.name}
    for key in ("label", "mode"):
        if getattr(leg, key):
            entry[key] = getattr(leg, key)
    if leg.range is not None:
        entry["range"] = _list(leg.range)
    last = chain.joints[-1]
    if getattr(last, "point", None) is not None:
        entry["platform"] = _list(chain.home_R.T @ (last.point - chain.home_r))
    joints, start = [], 0
    for joint in chain.joints:
        k = joint.n_coords
        j = {"type": "rigid" if joint.letter == "-" else joint.letter}
        if hasattr(joint, "point"):
            j["point"] = _list(joint.point)
        if joint.letter in ("R", "C"):
            j["axis"] = _list(joint.axis)
        elif joint.letter == "P":
            j["axis"] = _list(joint.direction)
        elif joint.letter in ("U", "S"):
            j["axes"] = [_list(a) for a in joint.axes]
        if k:
            values = chain.home_values[start : start + k]
            j["value"] = float(values[0]) if k == 1 else _list(values)
        if chain.actuated is not None and start <= chain.actuated < start + k:
            j["actuated"] = True
        if leg.limits is not None and k:
            lim = leg.limits[start : start + k]
            if np.isfinite(lim).any():
                j["limits"] = _list(lim[0]) if k == 1 else [_list(x) for x in lim]
        joints.append(j)
        start += k
    entry["joints"] = joints
    return entry


_BARE_KEY = re.compile(r"[A-Za-z0-9_-]+")
_ESCAPES = {"\\": "\\\\", '"': '\\"', "\b": "\\b", "\t": "\\t", "\n": "\\n", "\f": "\\f", "\r": "\\r"}


def _toml_string(s: str) -> str:
    out = []
    for c in s:
        if c in _ESCAPES:
            out.append(_ESCAPES[c])
        elif ord(c) < 32 or ord(c) == 127:
            out.append(f"\\u{ord(c):04x}")
        else:
            out.append(c)
    return '"' + "".join(out) + '"'


def _toml_key(k: str) -> str:
    """A bare key where TOML allows one, else a quoted key (a '.' would make a dotted key)."""
    return k if _BARE_KEY.fullmatch(k) else _toml_string(k)


def _toml_value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if np.isinf(v):  # joint limits only: no limit on that side
            return "inf" if v > 0 else "-inf"
        if not np.isfinite(v):
            raise ValueError(f"cannot write the non-finite number {v!r} to a model file")
        return repr(float(v))
    if isinstance(v, str):
        return _toml_string(v)
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{ " + ", ".join(f"{_toml_key(k)} = {_toml_value(x)}" for k, x in v.items()) + " }"
    raise TypeError(f"cannot write {type(v).__name__} to TOML")


def _toml_table(table: dict) -> str:
    return "".join(f"{_toml_key(k)} = {_toml_value(v)}\n" for k, v in table.items())


def _toml_section(name: str, table: dict) -> str:
    """[name] with its values; a table of tables under [design] ([design.variables.x], ...) as sub-sections."""
    nested = name.startswith("design")
    flat = {k: v for k, v in table.items() if not (nested and isinstance(v, dict))}
    out = f"\n[{name}]\n" + _toml_table(flat) if flat or not nested else ""
    for k, v in table.items():
        if nested and isinstance(v, dict):
            out += _toml_section(f"{name}.{_toml_key(k)}", v)
    return out


def model_to_toml(model: Manipulator, header: str = "", legs_as: str = "auto") -> str:
    """Serialise a model to TOML text (SI units): scalars and arrays inline, one table per section
    (``legs_as`` as :func:`model_to_dict`)."""
    doc = model_to_dict(model, legs_as)
    scalars = {k: v for k, v in doc.items() if not isinstance(v, dict) and k != "legs"}
    body = _toml_table(scalars)
    for key, value in doc.items():
        if isinstance(value, dict):
            body += _toml_section(_toml_key(key), value)
    for leg in doc["legs"]:
        if isinstance(leg.get("joints"), list):  # a chain leg: one joint per line
            joints = leg["joints"]
            rest = {k: v for k, v in leg.items() if k != "joints"}
            body += "\n[[legs]]\n" + _toml_table(rest) + "joints = [\n" + "".join(f"  {_toml_value(j)},\n" for j in joints) + "]\n"
        else:
            body += "\n[[legs]]\n" + _toml_table(leg)
    clean = lambda line: "".join(c if c == "\t" or not (ord(c) < 32 or ord(c) == 127) else " " for c in line)
    lines = "".join(f"# {clean(line)}\n" for line in header.splitlines()) if header else ""
    return lines + body


def save_model(model: Manipulator, path: str | Path, header: str = "", overwrite: bool = True) -> Path:
    """Write ``model`` as a TOML model file, atomically (a temporary file renamed into place).

    overwrite : replace an existing file (default); False refuses it with an OutputPathError.
    """
    from .outputs import write_text

    text = model_to_toml(model, header)
    return write_text(path, text, option="path", overwrite=overwrite)


# ---------------------------------------------------------------- trajectory CSV files

#: At most this many waypoints (rows after the header) in a trajectory CSV.
MAX_TRAJECTORY_ROWS = 100_000
#: A trajectory CSV larger than this [bytes] (64 MiB) is refused before it is read.
MAX_TRAJECTORY_BYTES = 64 * 1024**2
#: The longest field of a trajectory CSV [characters] (the csv module's default limit).
MAX_CSV_FIELD = 131_072


def _file_kind(mode: int) -> str:
    import stat

    for test, kind in ((stat.S_ISDIR, "a directory"), (stat.S_ISFIFO, "a FIFO (named pipe)"), (stat.S_ISCHR, "a character device"),
                       (stat.S_ISBLK, "a block device"), (stat.S_ISSOCK, "a socket")):
        if test(mode):
            return kind
    return "a special file"


def read_input_text(path: str | os.PathLike, what: str, max_bytes: int, error=None) -> str:
    """The UTF-8 text (a byte-order mark is dropped) of an input file that must be a regular file of at
    most ``max_bytes``: a FIFO, a device (/dev/zero) or a directory is refused before anything is read,
    so nothing blocks and nothing reads without end. Any file name is accepted. Raises ``error``
    (default :class:`ModelFileError`) naming the file: one line."""
    import stat

    error = error or ModelFileError
    path = Path(path)
    origin = path.name or str(path)
    try:  # O_NONBLOCK: opening a FIFO with no writer returns at once (then refused below)
        fd = os.open(path, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_CLOEXEC", 0))
    except (OSError, ValueError) as exc:
        raise error(f"{origin}: cannot read the {what}: {getattr(exc, 'strerror', None) or exc}") from None
    st = os.fstat(fd)
    if not stat.S_ISREG(st.st_mode) or st.st_size > max_bytes:
        os.close(fd)
        if not stat.S_ISREG(st.st_mode):
            raise error(f"{origin}: {_file_kind(st.st_mode)}, not a regular file; expected a {what}")
        raise error(f"{origin}: {st.st_size} bytes is too large for a {what} (at most {max_bytes} bytes)")
    with os.fdopen(fd, "rb") as fh:
        try:
            data = fh.read(max_bytes + 1)
        except OSError as exc:
            raise error(f"{origin}: cannot read the {what}: {exc.strerror or exc}") from None
    if len(data) > max_bytes:  # it grew while being read
        raise error(f"{origin}: more than {max_bytes} bytes is too large for a {what}")
    try:
        return data.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        raise error(f"{origin}: not a UTF-8 text file (byte {exc.start}); expected a {what}") from None


def _csv_rows(text: str, origin: str) -> list[tuple[int, list[str]]]:
    """(line in the file counted from 1, cells) of every non-blank CSV row, at most
    MAX_TRAJECTORY_ROWS + 2 of them (enough to tell that there are too many)."""
    import csv
    import io as _io

    reader = csv.reader(_io.StringIO(text, newline=""))
    rows = []
    line = 1
    try:
        for row in reader:
            if any(c.strip() for c in row):
                rows.append((line, row))
                if len(rows) > MAX_TRAJECTORY_ROWS + 1:
                    break
            line = reader.line_num + 1
    except csv.Error as exc:  # the longest field the csv module takes (csv.field_size_limit), or a stray NUL
        what = (f"a field longer than {csv.field_size_limit()} characters" if "field limit" in str(exc)
                else f"not a CSV row ({exc})")
        raise ModelFileError(f"{origin}: row {reader.line_num}: {what}; expected comma-separated numbers") from None
    return rows


def read_trajectory_csv(path: str | os.PathLike, model: Manipulator, samples: int = 401):
    """A CSV of waypoints (header ``t`` then the model's coordinate names, e.g. ``t,x,y,phi``; one row per
    time [s], strictly increasing, every entry finite) -> a piecewise linear :class:`TrajectorySpec` named
    after the file (any file name: its letters, digits and . _ + - make the trajectory's name).
    Waypoints outside the workspace box are counted in ``spec.outside`` (flagged).

    Bounded before any work: a regular file (not a FIFO, a device, a directory) of at most
    :data:`MAX_TRAJECTORY_BYTES`, at most :data:`MAX_TRAJECTORY_ROWS` waypoints, fields of at most
    :data:`MAX_CSV_FIELD` characters; UTF-8 with or without a byte-order mark.
    Raises ModelFileError naming the file, the row (its line in the file, counted from 1: the
    header is row 1) and the column; values as written in the file.
    """
    from .model import ModelError, trajectory_spec

    path = Path(path)
    origin = path.name or str(path)
    text = read_input_text(path, "trajectory CSV file", MAX_TRAJECTORY_BYTES)
    rows = _csv_rows(text, origin)
    expected = ["t", *model.parameterisation.coordinates]
    if not rows or [c.strip() for c in rows[0][1]] != expected:
        got = ",".join(c.strip() for c in rows[0][1])[:200] if rows else "an empty file"
        raise ModelFileError(f"{origin}: header: expected the columns {','.join(expected)} (time [s], then the "
                             f"coordinates of model {model.name!r}), got {got}")
    if len(rows) > MAX_TRAJECTORY_ROWS + 1:
        raise ModelFileError(f"{origin}: expected at most {MAX_TRAJECTORY_ROWS} waypoints")
    if len(rows) < 3:
        raise ModelFileError(f"{origin}: expected at least 2 waypoints (rows after the header), got {len(rows) - 1}")
    data = np.empty((len(rows) - 1, len(expected)))
    for k, (i, row) in enumerate(rows[1:]):
        if len(row) != len(expected):
            raise ModelFileError(f"{origin}: row {i}: expected {len(expected)} values ({','.join(expected)}), got {len(row)}")
        for j, cell in enumerate(row):
            if len(cell) > MAX_CSV_FIELD:
                raise ModelFileError(f"{origin}: row {i}, column {expected[j]}: a field of {len(cell)} characters; "
                                     f"expected a number (at most {MAX_CSV_FIELD} characters)")
            try:
                value = float(cell)
            except ValueError:
                value = float("nan")
            if not np.isfinite(value):
                raise ModelFileError(f"{origin}: row {i}, column {expected[j]}: expected a finite number, got {cell.strip()[:80]!r}")
            data[k, j] = value
        if k and not data[k, 0] > data[k - 1, 0]:
            raise ModelFileError(f"{origin}: column t: expected strictly increasing times [s], got "
                                 f"{rows[k][1][0].strip()} in row {rows[k][0]} then {row[0].strip()} in row {i}")
    stem = re.sub(r"[^A-Za-z0-9_.+-]", "_", path.stem)
    name = re.sub(r"^[^A-Za-z0-9]+", "", stem)[:64] or "trajectory"  # the name rule of names redkin writes
    try:
        return trajectory_spec(name, {"t": data[:, 0].tolist(), "poses": data[:, 1:].tolist(), "samples": samples},
                               model.parameterisation, model.windows, model.workspace)
    except ModelError as exc:
        field = {"t": "column t"}.get(exc.field.rsplit(".", 1)[-1], exc.field)
        raise ModelFileError(f"{origin}: {field}: {exc.detail}") from None


def write_trajectory_csv(path: str | os.PathLike, model: Manipulator, t, poses, overwrite: bool = True) -> Path:
    """Times (T,) [s] and poses (T, n) as the CSV :func:`read_trajectory_csv` reads (exact floats)."""
    from .outputs import write_text

    t, poses = np.asarray(t, dtype=float), np.asarray(poses, dtype=float)
    lines = [",".join(["t", *model.parameterisation.coordinates])]
    lines += [",".join(repr(float(x)) for x in (ti, *p)) for ti, p in zip(t, poses)]
    return write_text(path, "\n".join(lines) + "\n", option="path", overwrite=overwrite)


# ---------------------------------------------------------------- result files


def jsonable(x):
    """Plain JSON types from numpy results: arrays -> lists, numpy scalars -> Python, and +-inf /
    NaN (unreachable, singular) -> None, since JSON has no infinity."""
    if isinstance(x, dict):
        return {k: jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [jsonable(v) for v in x]
    if isinstance(x, np.ndarray):
        return jsonable(x.tolist())
    if isinstance(x, (bool, np.bool_)):
        return bool(x)
    if isinstance(x, (np.integer, int)):
        return int(x)
    if isinstance(x, (np.floating, float)):
        return float(x) if np.isfinite(x) else None
    return x


WORKSPACE_SUFFIXES = (".npz", ".csv")


def save_workspace(wmap, path: str | Path, overwrite: bool = True, option: str = "--out", coordinates=None) -> Path:
    """Write a WorkspaceMap: ``.npz`` (arrays on the grid) or ``.csv`` (one row per sample, the
    pose columns named ``coordinates``, e.g. the model's ``z, beta, gamma``; default p0, p1, ...),
    atomically (a temporary file beside ``path``, renamed into place when complete)."""
    from .outputs import atomic_file, check_file

    path = check_file(path, option, WORKSPACE_SUFFIXES, overwrite)
    with atomic_file(path, option, WORKSPACE_SUFFIXES, overwrite) as tmp:
        _write_workspace(wmap, tmp, coordinates)
    return path


def _write_workspace(wmap, path: Path, coordinates=None) -> None:
    pts = wmap.grid.points().reshape(-1, wmap.grid.n)
    ev = wmap.evaluation
    s = len(ev.subsets)
    suffix = path.suffix.lower()
    if suffix == ".npz":
        with open(path, "wb") as f:  # a file object: savez would append ".npz" to a name ending in ".NPZ"
            np.savez_compressed(
                f, points=wmap.grid.points(), lfni=ev.lfni, E=ev.E, E_dir=ev.E_dir, argmin=ev.argmin,
                reachable=ev.reachable, reason=ev.reason, stroke_violated=ev.stroke_violated, q=ev.q,
                subsets=np.array(ev.subsets) + 1, lower=wmap.grid.lower, upper=wmap.grid.upper, step=wmap.grid.step,
            )
    elif suffix == ".csv":
        names = list(coordinates) if coordinates is not None else [f"p{k}" for k in range(wmap.grid.n)]
        E = ev.E.reshape(-1, s)
        header = names + ["lfni", "reachable", "reason", "best_legs"] + [
            "E_" + "".join(str(i + 1) for i in legs) for legs in ev.subsets
        ]
        legs = np.array(["".join(str(i + 1) for i in sub) for sub in ev.subsets] + [""])
        rows = [header]
        for k in range(pts.shape[0]):
            rows.append(
                [f"{x:.10g}" for x in pts[k]]
                + [f"{ev.lfni.flat[k]:.10g}", str(int(ev.reachable.flat[k])), str(int(ev.reason.flat[k])), legs[ev.argmin.flat[k]]]
                + [f"{x:.10g}" for x in E[k]]
            )
        path.write_text("\n".join(",".join(r) for r in rows) + "\n", encoding="utf-8")
    else:  # pragma: no cover - check_file accepted only WORKSPACE_SUFFIXES
        raise ValueError(f"--out: expected a .npz or .csv file name, got {str(path)!r}")


# ---------------------------------------------------------------- design variables (issue #11)

_PATH_STEP = re.compile(r"([A-Za-z_][A-Za-z0-9_]*)((?:\[(?:\*|[0-9]+)\])*)")


def _path_targets(doc, path: str, where: str) -> list[tuple[list, int | None]]:
    """The numbers a design path names: (container list, index or None for the whole vector) pairs.

    ``legs[1].joints[2].point[1]``: keys separated by '.', list indices counted from 1, ``[*]`` every
    entry; the last index (if any) picks one component of a vector.
    """
    steps = path.split(".")
    nodes = [doc]
    for k, step in enumerate(steps):
        m = _PATH_STEP.fullmatch(step)
        if m is None:
            raise ModelFileError(f"{where}: {path!r}: expected keys and [index] (from 1) or [*], e.g. legs[1].platform[2]")
        key, indices = m.group(1), re.findall(r"\[(\*|[0-9]+)\]", m.group(2))
        nxt = []
        for node in nodes:
            if not isinstance(node, dict) or key not in node:
                raise ModelFileError(f"{where}: {path!r}: no field {key!r} there")
            nxt.append(node[key])
        nodes = nxt
        last = k == len(steps) - 1
        for j, ix in enumerate(indices):
            if last and j == len(indices) - 1 and ix != "*":  # a component of the vectors reached
                i = int(ix) - 1
                out = []
                for node in nodes:
                    if not isinstance(node, list) or not 0 <= i < len(node) or not isinstance(node[i], (int, float)):
                        raise ModelFileError(f"{where}: {path!r}: index {ix} does not name a number (counted from 1)")
                    out.append((node, i))
                return out
            nxt = []
            for node in nodes:
                if not isinstance(node, list):
                    raise ModelFileError(f"{where}: {path!r}: {key!r} is not a list")
                if ix == "*":
                    nxt.extend(node)
                elif 1 <= int(ix) <= len(node):
                    nxt.append(node[int(ix) - 1])
                else:
                    raise ModelFileError(f"{where}: {path!r}: index {ix} outside 1..{len(node)}")
            nodes = nxt
    out = []
    for node in nodes:
        if not isinstance(node, list) or not all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in node):
            raise ModelFileError(f"{where}: {path!r}: does not name a number or a vector of numbers")
        out.extend((node, i) for i in range(len(node)))
    return out


def _rotate_targets(doc, path: str, where: str) -> list[list]:
    """The 3-vectors a ``rotate`` path names (each a list of 3 numbers, edited in place): a point or a
    direction (``legs[1].joints[1].point``, ``legs[*].platform``), or every direction of a list
    (``legs[1].joints[1].axes[*]``); a single component is refused (a rotation moves whole vectors)."""
    try:
        pairs = _path_targets(doc, path, where)
    except ModelFileError as exc:
        raise ModelFileError(f"{exc} (rotate names whole 3-vectors; for a list of directions such as axes write axes[*])") from None
    vectors: dict = {}
    for c, i in pairs:
        vectors.setdefault(id(c), (c, set()))[1].add(i)
    for c, idx in vectors.values():
        if len(c) != 3 or idx != {0, 1, 2}:
            raise ModelFileError(f"{where}: {path!r}: rotate needs whole 3-vectors (a point [m] or a direction), "
                                 f"not {'a component' if len(idx) == 1 else f'a vector of {len(c)} numbers'}")
    return [c for c, _ in vectors.values()]


def rotation_about(axis, angle: float) -> np.ndarray:
    """(3, 3) rotation by ``angle`` [rad] about the unit ``axis`` (3,) through the origin, right-handed
    (Rodrigues: R = I + sin(a) [k]x + (1 - cos(a)) [k]x^2)."""
    k = np.asarray(axis, float)
    K = np.array([[0.0, -k[2], k[1]], [k[2], 0.0, -k[0]], [-k[1], k[0], 0.0]])
    return np.eye(3) + np.sin(angle) * K + (1.0 - np.cos(angle)) * (K @ K)


#: A P joint runs along the line of its neighbours' centres when |sin| of the angle is below this.
ALONG_LINE_TOL = 1e-9


def _reaim_prismatic(doc: dict, before: dict) -> None:
    """After a design edit, a P joint of a joint chain that ran along the line of its neighbouring joints'
    centres (a UPS, RPR, UPU leg: the actuator is the joint-centre distance) still does: its axis turns to
    the new line (same sense) and its reference value changes by the change of the distance. A P joint
    whose neighbours did not move, or that was off that line (an offset slider), is left as written."""
    for leg, old in zip(doc.get("legs") or [], before.get("legs") or []):
        joints, was = leg.get("joints"), old.get("joints")
        if not isinstance(joints, list):
            continue
        for k in range(1, len(joints) - 1):
            j, prev, nxt = joints[k], joints[k - 1], joints[k + 1]
            if j.get("type") != "P" or "point" not in prev or "point" not in nxt:
                continue
            d0 = np.subtract(was[k + 1]["point"], was[k - 1]["point"])
            d1 = np.subtract(nxt["point"], prev["point"])
            if np.array_equal(d0, d1) or not np.linalg.norm(d0) > 0 or not np.linalg.norm(d1) > 0:
                continue
            a = np.asarray(was[k]["axis"], float)
            a = a / np.linalg.norm(a)
            u0 = d0 / np.linalg.norm(d0)
            if np.linalg.norm(np.cross(a, u0)) > ALONG_LINE_TOL:
                continue  # an offset slider: its axis is a design choice of its own
            sense = 1.0 if a @ u0 > 0 else -1.0
            j["axis"] = (sense * d1 / np.linalg.norm(d1)).tolist()
            if "value" in j:
                j["value"] = float(was[k]["value"]) + sense * float(np.linalg.norm(d1) - np.linalg.norm(d0))


def design_form(model: Manipulator) -> str:
    """How design paths address the model: 'distance' (legs[i].base / .platform, three-letter legs)
    for a model of distance legs with an explicit pattern, else 'auto' (the file's joint chains)."""
    try:
        model_to_dict(model, "distance")
        return "distance"
    except InputError:
        return "auto"


def design_builder(model: Manipulator):
    """x (k,) -> the model with its [design.variables] applied (issue #11).

    Each variable scales (value * x / default) or moves (value + x - default) the numbers its paths
    name in the model's TOML structure (:func:`design_form`), or rotates the 3-vectors its ``rotate``
    paths name about the axis through the origin by (x - default) [rad] (:func:`rotation_about`;
    rotations apply after the scales and offsets). A P joint between two joint centres that ran along
    their line keeps doing so (:func:`_reaim_prismatic`). x = the defaults gives the model back.
    The result's [design] table carries x as the new defaults (and, for the RPU-UPR-2UPU family,
    the lambda read back from the geometry), so a written optimum is a model file to start from.
    """
    variables = dict(model.design.get("variables") or {})
    form = design_form(model)
    base = model_to_dict(model, form)
    names = list(variables)
    for name in names:  # every path is checked once, before any optimisation
        for kind in ("scale", "offset"):
            for path in variables[name].get(kind, ()):
                _path_targets(copy.deepcopy(base), path, f"design.variables.{name}.{kind}")
        for k, rot in enumerate(variables[name].get("rotate", ()), start=1):
            for path in rot["paths"]:
                _rotate_targets(copy.deepcopy(base), path, f"design.variables.{name}.rotate[{k}].paths")

    def build(x) -> Manipulator:
        doc = copy.deepcopy(base)
        targets, turns = [], []
        for name, value in zip(names, np.asarray(x, float)):
            var = variables[name]
            for path in var.get("scale", ()):
                targets += [(c, i, "scale", value / var["default"]) for c, i in _path_targets(doc, path, name)]
            for path in var.get("offset", ()):
                targets += [(c, i, "offset", value - var["default"]) for c, i in _path_targets(doc, path, name)]
            for rot in var.get("rotate", ()):
                if value != var["default"]:
                    R = rotation_about(rot["axis"], value - var["default"])
                    turns += [(v, R) for path in rot["paths"] for v in _rotate_targets(doc, path, name)]
        for c, i, kind, f in targets:  # every target is found before any change
            c[i] = c[i] * f if kind == "scale" else c[i] + f
        for v, R in turns:
            v[:] = (R @ np.asarray(v, float)).tolist()
        if targets or turns:
            _reaim_prismatic(doc, base)
        doc["design"]["variables"] = {
            n: {**variables[n], "default": float(v)} for n, v in zip(names, np.asarray(x, float))}
        built = model_from_dict(doc, f"model {model.name!r} at design {np.round(np.asarray(x, float), 6).tolist()}")
        if form == "distance" and model.reference is not None:
            built = built.replace(reference=model.reference)
        if built.design.get("family") == "rpu-upr-2upu" and "lambda" in built.design:
            from .cases.paper import design_vector
            built = built.replace(design={**built.design, "lambda": design_vector(built).tolist()})
        return built

    return build


def design_problem(model: Manipulator, max_memory=None):
    """The :class:`redkin.design.ModelDesignProblem` of a model's [design] table."""
    from .design import ModelDesignProblem

    return ModelDesignProblem(model, design_builder(model), max_memory)
