"""One element-wise function for one run's lists of floats and for a batch's arrays.

The law's single run (the node's 1 kHz path) keeps every per-joint vector
as a Python list (or tuple) of ``n`` floats (numpy on ``(2,)`` arrays costs about ten
times as much per operation); a batch keeps ``(..., n)`` arrays.
:func:`per_joint` applies the same element-wise function to either: joint
by joint on the floats, once on the arrays (numpy broadcasts). The numbers
are the same: an IEEE operation on two doubles gives the same double in
Python and in numpy.
"""

from __future__ import annotations

__all__ = ["per_joint"]


def per_joint(f, *vectors):
    """``f`` element-wise over ``vectors``: per joint on lists of floats (a list back), or once on arrays.

    The first vector decides: a list (or tuple) means all are sequences of floats of the same length.

    >>> per_joint(lambda a, b: a - 2.0 * b, [1.0, 2.0], [0.5, 0.25])
    [0.0, 1.5]
    >>> import numpy as np
    >>> per_joint(lambda a, b: a - 2.0 * b, np.array([1.0, 2.0]), np.array([0.5, 0.25])).tolist()
    [0.0, 1.5]
    """
    first = type(vectors[0])
    if first is list or first is tuple:
        return list(map(f, *vectors))
    return f(*vectors)
