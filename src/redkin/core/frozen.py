"""Frozen dataclasses across processes: a copy restores the state its original was built with.

The model's objects (joints, chains, derived motions, legs, the manipulator) are frozen dataclasses
whose ``__post_init__`` checks every field and stores it normalised: read-only arrays, read-only
mappings, tuples. :class:`Frozen` makes a pickle of one (every Dask or process-pool worker receives
its model so) and ``copy.deepcopy`` restore that state as it is, through :func:`restore`, instead of
calling the constructor again: what the constructor checked or computed once (for a chain model:
leg inverse kinematics, the screw check) is not done again on every worker, and the copy holds the
same bits. The state comes from an instance that passed its checks; a pickle is trusted input in any
case (loading one runs code of the pickler's choosing), so none is ever read from an untrusted source.
"""

from __future__ import annotations

from types import MappingProxyType

import numpy as np


class Frozen:
    """Base of a frozen dataclass that a pickle or a deep copy restores without its constructor."""

    __slots__ = ()

    def __reduce__(self):
        state = dict(self.__dict__)
        proxies = tuple(k for k, v in state.items() if isinstance(v, MappingProxyType))
        for k in proxies:  # a mappingproxy does not pickle: sent as a dict, wrapped again on arrival
            state[k] = dict(state[k])
        return restore, (type(self), state, proxies)


def restore(cls: type, state: dict, proxies: tuple = ()):
    """The instance of ``cls`` (a :class:`Frozen` subclass) holding ``state`` (its ``__dict__`` as
    :meth:`Frozen.__reduce__` gave it), made without the constructor. Arrays are made read-only again
    (a pickle of protocol < 5 drops the flag), the ``proxies`` fields read-only mappings again."""
    obj = object.__new__(cls)
    for value in state.values():
        _read_only(value)
    obj.__dict__.update({k: MappingProxyType(v) if k in proxies else v for k, v in state.items()})
    return obj


def _read_only(value) -> None:
    """Clear the write flag of every array in ``value`` and in its tuples, lists and dicts (the objects
    inside restore themselves)."""
    if isinstance(value, np.ndarray):
        value.setflags(write=False)
    elif isinstance(value, (tuple, list)):
        for v in value:
            _read_only(v)
    elif isinstance(value, dict):
        for v in value.values():
            _read_only(v)
