"""Labelled ``Float64MultiArray`` layouts, packed to and from numpy.

A layout is a sequence of named blocks. In the message each block is one
``MultiArrayDimension``: ``label`` = block name, ``size`` = its length,
``stride`` = its offset in ``data`` (``data_offset`` is 0). So a bag is
self-describing: any reader recovers the fields from the layout alone
(:func:`unpack_labelled`), without this module.

``DIAGNOSTICS`` is the controller's per-step diagnostics message. Per-joint
blocks have length ``n`` (2 here); scalars length 1. ``flags`` is a bit
field of :data:`FLAGS`.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .names import JOINTS

__all__ = ["Layout", "DIAGNOSTICS", "DIAGNOSTIC_FIELDS", "FLAGS", "unpack_labelled"]

#: (name, per_joint, meaning). Order is the order in ``data``.
DIAGNOSTIC_FIELDS = (
    ("t", False, "sim time of the JointState this step answers [s]"),
    ("q", True, "measured joint position [rad]"),
    ("dq", True, "measured joint velocity [rad/s]"),
    ("yd", True, "reference y_d(t) [rad]"),
    ("yd_dot", True, "reference derivative [rad/s]"),
    ("pos_lo", True, "position lower bound [rad] (eq. 3)"),
    ("pos_hi", True, "position upper bound [rad] (eq. 3)"),
    ("vel_lo", True, "velocity lower bound [rad/s] (eq. 3)"),
    ("vel_hi", True, "velocity upper bound [rad/s] (eq. 3)"),
    ("trk_lo", True, "tracking-error lower bound (mapped coordinates, Remark 10)"),
    ("trk_hi", True, "tracking-error upper bound (mapped coordinates, Remark 10)"),
    ("eps1", True, "mapped position eps1 = Phi1^-1(q) (eq. 7)"),
    ("eps2", True, "mapped velocity eps2 = Phi2^-1(q') (eq. 7)"),
    ("eps_r", True, "mapped reference Phi1^-1(y_d)"),
    ("e1", True, "e1 = eps1 - eps_r (eq. 9)"),
    ("eps_e", True, "mapped tracking error Phie^-1(e1)"),
    ("e2", True, "e2 = eps2 - a_d (eq. 10)"),
    ("v1", True, "compensated error v1 = eps_e - zeta1 (eq. 11)"),
    ("v2", True, "compensated error v2 = e2 - zeta2 (eq. 12)"),
    ("zeta1", True, "compensating signal zeta1 (eq. 13)"),
    ("zeta2", True, "compensating signal zeta2 (eq. 14)"),
    ("a", True, "virtual control a (eq. 16)"),
    ("a_d", True, "filtered virtual control a_d (eq. 15)"),
    ("D_hat", True, "observer estimate D_hat (eq. 6)"),
    ("Wphi", True, "network output W_hat^T phi (eq. 4)"),
    ("tau_cmd", True, "torque of the law before saturation [N m] (eq. 17)"),
    ("tau", True, "torque published, after saturation [N m]"),
    ("w_norm", False, "Frobenius norm of W_hat"),
    ("compute_us", False, "wall time of the control step [us]"),
    ("flags", False, "bit field, see FLAGS"),
    ("mode", False, "supervisor mode: 0 waiting, 1 tracking (the law), 2 recovering, 3 holding; nan without it"),
    ("reason", False, "code of this step's supervisor transition (ftc_controller.supervisor.REASONS), 0 none"),
    ("trk_use_lo", True, "tracking-error lower bound in use: trk_lo re-planned at the last engagement (Remark 10)"),
    ("trk_use_hi", True, "tracking-error upper bound in use: trk_hi re-planned at the last engagement (Remark 10)"),
)

#: Bits of the ``flags`` field.
FLAGS = {
    "engaged": 1 << 0,          # the law ran and its torque was published
    "saturated": 1 << 1,        # a torque hit its limit this step
    "margin_floored": 1 << 2,   # a map margin was floored (state at a bound)
    "outside_bounds": 1 << 3,   # a state on/outside its bound: not engaged
    "recovering": 1 << 4,       # the supervisor's recovery law ran and its torque was published
}


@dataclass(frozen=True)
class Layout:
    """Named blocks of a ``Float64MultiArray`` (see the module doc)."""

    blocks: tuple[tuple[str, int], ...]
    offsets: dict = field(init=False, repr=False, compare=False)

    def __post_init__(self):
        offsets, at = {}, 0
        for name, size in self.blocks:
            if name in offsets:
                raise ValueError(f"duplicate block {name!r} in layout")
            offsets[name] = (at, size)
            at += size
        object.__setattr__(self, "offsets", offsets)

    @property
    def size(self) -> int:
        return sum(size for _, size in self.blocks)

    def slice(self, name: str) -> slice:
        at, size = self.offsets[name]
        return slice(at, at + size)

    def pack(self, values: dict, out: np.ndarray | None = None) -> np.ndarray:
        """Flat float64 array of ``values`` (missing blocks are NaN)."""
        if out is None:
            out = np.full(self.size, np.nan)
        for name, value in values.items():
            out[self.slice(name)] = value
        return out

    def unpack(self, data) -> dict[str, np.ndarray]:
        """Dict of block name -> array (length-1 blocks stay arrays)."""
        data = np.asarray(data, dtype=float)
        if data.shape[-1] != self.size:
            raise ValueError(f"data has {data.shape[-1]} values, layout expects {self.size}")
        return {name: data[..., self.slice(name)] for name, _ in self.blocks}

    def to_msg_layout(self):
        """The ``std_msgs/MultiArrayLayout`` describing this layout."""
        from std_msgs.msg import MultiArrayDimension, MultiArrayLayout

        dims = [MultiArrayDimension(label=name, size=size, stride=self.offsets[name][0])
                for name, size in self.blocks]
        return MultiArrayLayout(dim=dims, data_offset=0)

    @classmethod
    def from_dims(cls, dims) -> "Layout":
        """Rebuild a layout from message dimensions (anything with label and size)."""
        return cls(tuple((d.label, int(d.size)) for d in dims))


def diagnostics_layout(n_joints: int = len(JOINTS)) -> Layout:
    """The diagnostics layout for ``n_joints`` joints."""
    return Layout(tuple((name, n_joints if per_joint else 1)
                        for name, per_joint, _ in DIAGNOSTIC_FIELDS))


DIAGNOSTICS = diagnostics_layout()


def unpack_labelled(dims, data) -> dict[str, np.ndarray]:
    """Fields of any message written with a labelled layout (offsets from ``stride``)."""
    data = np.asarray(data, dtype=float)
    return {d.label: data[..., int(d.stride):int(d.stride) + int(d.size)] for d in dims}
