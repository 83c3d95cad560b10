"""Read-only values for :class:`~.motion.MotionPlan`: arrays that refuse writes and JSON records
that refuse edits, so that a plan shared by tests, campaign workers or the viewer cannot change.

The records are ``dict`` / ``list`` subclasses rather than ``MappingProxyType`` / tuples: they
stay JSON-serializable, pass the ``isinstance(meta, dict)`` checks of their readers and compare
equal to the dicts and lists they were made from.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any, NoReturn

import numpy as np


def _refuse(self: Any, *args: Any, **kwargs: Any) -> NoReturn:
    raise TypeError(
        f"{type(self).__name__} is read-only: derive a new plan with dataclasses.replace"
    )


class FrozenDict(dict):
    """A ``dict`` whose items cannot be set, deleted or updated."""

    __slots__ = ()
    __setitem__ = __delitem__ = __ior__ = _refuse
    clear = pop = popitem = setdefault = update = _refuse

    def __reduce__(self) -> tuple[type, tuple[dict]]:
        return (FrozenDict, (dict(self),))


class FrozenList(list):
    """A ``list`` whose items cannot be set, deleted, added or reordered."""

    __slots__ = ()
    __setitem__ = __delitem__ = __iadd__ = __imul__ = _refuse
    append = extend = insert = pop = remove = clear = sort = reverse = _refuse

    def __reduce__(self) -> tuple[type, tuple[list]]:
        return (FrozenList, (list(self),))


def readonly_array(value: Any) -> np.ndarray:
    """A read-only copy of ``value`` (the plan owns it: no caller's array is frozen or aliased)."""
    out = np.array(value)
    out.setflags(write=False)
    return out


def freeze_arrays(arrays: Mapping[str, Any]) -> FrozenDict:
    """``{name: read-only copy}`` of a mapping of arrays."""
    return FrozenDict({k: readonly_array(v) for k, v in arrays.items()})


def freeze_record(value: Any) -> Any:
    """A deep read-only copy of a JSON-like record: mappings become :class:`FrozenDict`, lists
    :class:`FrozenList`, tuples stay tuples of frozen items, arrays read-only copies."""
    if isinstance(value, Mapping):
        return FrozenDict({k: freeze_record(v) for k, v in value.items()})
    if isinstance(value, list):
        return FrozenList(freeze_record(v) for v in value)
    if isinstance(value, tuple):
        return tuple(freeze_record(v) for v in value)
    if isinstance(value, np.ndarray):
        return readonly_array(value)
    return value
