"""The one converter from design values to JSON-able plain data."""

from collections.abc import Mapping
import math
from typing import Any

import numpy as np


def plain(value: Any, keep_nonfinite: bool = False) -> Any:
    """
    Return ``value`` as plain Python data that ``json.dumps`` accepts.

    Mappings become dicts with str keys; lists, tuples and numpy arrays
    become lists; numpy scalars become Python scalars.  Other values are
    returned as they are.

    Parameters
    ----------
    value : Any
        The value to convert (converted recursively).
    keep_nonfinite : bool, optional
        Keep NaN and inf floats as floats (for YAML, which has them)
        instead of turning them into None (JSON has no NaN).

    Returns
    -------
    Any
        The plain-data form of ``value``.

    """
    if isinstance(value, np.ndarray):
        value = value.tolist()
    if isinstance(value, Mapping):
        return {str(k): plain(v, keep_nonfinite) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [plain(v, keep_nonfinite) for v in value]
    if isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, float) and not keep_nonfinite \
            and not math.isfinite(value):
        return None
    return value


__all__ = ['plain']
