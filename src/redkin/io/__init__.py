"""File formats, the outer shell: serialisers only, each module reading or writing one kind of file.

    from redkin.io import load_model, save_model, model_to_toml, read_trajectory_csv, save_workspace

- :mod:`.toml_read`: a model file -> :class:`~redkin.model.Manipulator` (:func:`load_model`,
  :func:`model_from_toml`, :func:`model_from_dict`), every field validated on loading
- :mod:`.bounds`: the bounds on the work a model file can cause, checked before the work
- :mod:`.toml_write`: a model -> its TOML structure and text (:func:`model_to_dict`, :func:`model_to_toml`,
  :func:`save_model`)
- :mod:`.trajectory_csv`: waypoints as CSV (:func:`read_trajectory_csv`, :func:`write_trajectory_csv`)
- :mod:`.results`: result files (:func:`jsonable`, :func:`save_workspace` as .npz or .csv)
- :mod:`.files`: bounded reading of an input file, and :class:`ModelFileError`

The public names are re-exported here; a private helper is imported from the module that defines it.
"""

from .bounds import (
    MAX_COUNTERPARTS,
    MAX_DEPTH,
    MAX_FILE_BYTES,
    MAX_JOINTS,
    MAX_KEY_PARTS,
    MAX_KEYS,
    MAX_LEGS,
    check_counterparts,
    check_document_bounds,
    check_text_bounds,
    read_model_bytes,
)
from .files import ModelFileError, read_input_text
from .results import WORKSPACE_SUFFIXES, jsonable, save_workspace
from .toml_read import (
    AXIS_KEYS,
    CHAIN_LEG_KEYS,
    JOINT_KEYS,
    LEG_KEYS,
    LEG_REQUIRED,
    MOTION_KEYS,
    TOP_KEYS,
    WINDOW_KEYS,
    WORKSPACE_KEYS,
    load_model,
    model_from_dict,
    model_from_toml,
    shipped_models,
)
from .toml_write import model_to_dict, model_to_toml, save_model
from .trajectory_csv import MAX_CSV_FIELD, MAX_TRAJECTORY_BYTES, MAX_TRAJECTORY_ROWS, read_trajectory_csv, write_trajectory_csv

__all__ = [
    "ModelFileError", "shipped_models", "load_model", "model_from_toml", "model_from_dict", "read_model_bytes",
    "check_text_bounds", "check_document_bounds", "check_counterparts", "model_to_dict", "model_to_toml", "save_model",
    "read_input_text", "read_trajectory_csv", "write_trajectory_csv", "jsonable", "save_workspace", "WORKSPACE_SUFFIXES",
    "TOP_KEYS", "LEG_KEYS", "CHAIN_LEG_KEYS", "JOINT_KEYS", "MOTION_KEYS", "LEG_REQUIRED", "WORKSPACE_KEYS",
    "WINDOW_KEYS", "AXIS_KEYS", "MAX_FILE_BYTES", "MAX_KEY_PARTS", "MAX_KEYS", "MAX_DEPTH", "MAX_LEGS", "MAX_JOINTS",
    "MAX_COUNTERPARTS", "MAX_TRAJECTORY_ROWS", "MAX_TRAJECTORY_BYTES", "MAX_CSV_FIELD",
]
