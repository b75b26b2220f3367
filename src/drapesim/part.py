"""The base of the State's parts (drapesim.state): named arrays and numbers that carry
from one step to the next, with their checkpoint, below the Model's layer so that what
the Model builds (the selective mass scaling's matrix) can be one."""

from __future__ import annotations

from typing import ClassVar

import numpy as np

from drapesim.errors import InputError


def copy_into(target: np.ndarray, value: np.ndarray, name: str) -> None:
    """Copy a checkpointed array into its preallocated place (shape and type checked)."""
    value = np.asarray(value)
    if value.shape != target.shape or value.dtype != target.dtype:
        raise InputError(f"checkpoint array '{name}' has shape {value.shape} "
                         f"({value.dtype}), expected {target.shape} ({target.dtype})")
    np.copyto(target, value)


class Part:
    """A named piece of State that a stage owns: the arrays (ARRAYS) and numbers
    (SCALARS) that carry from one step to the next, all checkpointed.

    OPTIONAL names those that checkpoints of older versions lack (they keep their
    initial value), LEGACY the names older checkpoints gave them. Work arrays that a
    step rewrites before it reads them are not state: they belong to the stage.
    """

    ARRAYS: ClassVar[tuple[str, ...]] = ()
    SCALARS: ClassVar[tuple[str, ...]] = ()
    OPTIONAL: ClassVar[tuple[str, ...]] = ()
    LEGACY: ClassVar[dict[str, str]] = {}

    def checkpoint_data(self) -> tuple[dict[str, np.ndarray], dict[str, float | int]]:
        """(arrays, scalars) by name."""
        return ({a: getattr(self, a) for a in self.ARRAYS},
                {n: getattr(self, n) for n in self.SCALARS})

    def restore(self, arrays: dict[str, np.ndarray], scalars: dict, where: str) -> None:
        """Put back what checkpoint_data() returned (the arrays' shapes and types
        checked); ``where`` prefixes the names in messages."""
        def put_array(name, value, key):
            copy_into(getattr(self, name), value, f"{where}.{key}")

        def put_number(name, value, _key):
            setattr(self, name, type(getattr(self, name))(value))

        for names, source, put in ((self.ARRAYS, arrays, put_array),
                                   (self.SCALARS, scalars, put_number)):
            for name in names:
                key = name if name in source else self.LEGACY.get(name)
                if key in source:
                    put(name, source[key], key)
                elif name not in self.OPTIONAL:
                    raise InputError(f"checkpoint lacks {where}.{name} (written by "
                                     "another kind of run?)")
        self.after_restore()

    def after_restore(self) -> None:
        """Invalidate what is derived from the state (caches); nothing by default."""
