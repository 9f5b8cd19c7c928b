"""Recovery law for states outside the paper's domain: a bounded, velocity-governed PD+ with gravity compensation.

The paper's law (eqs. 7-17 of [1]) is defined only while every state is
strictly inside its bounds (eq. 3: ``eps = ln((x - lo)/(hi - x))`` is finite
there only). After an outage, a fall or any fault the state may be far
outside; this law brings it back strictly inside with a margin, with the
torque inside ``torque_limit``, and hands over (``ftc_controller.supervisor``).

What it is
----------
A saturated PD with gravity compensation (Takegaki & Arimoto [2]; bounded
inputs: Kelly [3], Zavala-Rio & Santibanez [4]), written in cascade form --
a position loop giving a velocity set-point, a velocity loop giving an
acceleration -- with the velocity set-point limited by a braking curve
(the viability bound of Del Prete [5]). Per joint, on the bounds shrunk by
``margin`` (fraction of the width: ``lo_m = lo + m (hi - lo)``, ``hi_m = hi - m (hi - lo)``)::

    r      = clip(y_d, plo_m, phi_m)                     target: the reference clipped into the shrunk box
    r'     = y_d' where y_d was inside, else the bound's rate; clipped into [vlo_m, vhi_m]
    v_fb   = r' - kp (q - r)                             position loop
    v*     = min(v_fb, -kp (q - phi_m))   if q > phi_m   (above the box: strictly inward)
             max(v_fb,  kp (plo_m - q))   if q < plo_m   (below the box: strictly inward)
    v*     = clip(v*, v_lo, v_hi)                        braking curve, see below
    a*     = kv (v* - q')                                velocity loop
    a_b    = kv (clip(q', v_lo, v_hi) - q'),  a_r = a* - a_b     braking part first, then the rest
    tau    = G(q) + s1 M(q) a_b + s2 M(q) a_r
    s1     = max{s in [0, 1]: |G_i + s (M a_b)_i| <= L_i for all i}, s2 likewise on what is left

Braking curve (viability, [5]; ``alpha`` the deceleration reserved per joint,
:func:`braking_decel`): inside the box the velocity toward a side is limited
to what can be braked to the side's own rate over the distance left,
``v_hi = min(vhi_m, phi_m' + sqrt(2 alpha (phi_m - q)))`` (mirror for
``v_lo``). Above the box (``q > phi_m``): ``v_hi = min(0, hi' +
sqrt(2 (alpha/4) (hi - q)^+))`` -- stop moving out, and keep up with a bound
that comes down -- and ``v_lo = -sqrt(vlo_m^2 + 2 alpha (q - hi)^+)``: past
the true bound ``hi`` the joint may come back faster than its velocity
bound, braking to ``|vlo_m|`` as it re-enters, so position and velocity
re-enter together; between ``hi`` and the box it stays inside its velocity
bounds (mirror below the box). ``alpha / 4`` near a bound because the
first-order velocity loop lags a curve drawn at the full ``alpha``
(measured: starts 7 mm from a bound rising at 0.5 rad/s crossed it).

Model use. ``M(q)`` is allowed by Assumption 3 of [1]. **Gravity ``G(q)``
from the model is a design choice of the recovery law only** (the paper's
law does not use it): a fallen arm is back inside in about a second with it;
without it the bounded torque fights an uncompensated load of up to
``(p4 + p5) g`` (23 N m on joint 1 of the paper's arm, lc = 0.5 m). ``C`` is
not used (the velocity loop dominates it at recovery speeds).

Never pushes a joint further out. The torque is ``G + s1 M a_b + s2 M a_r``
with scales ``s1, s2 >= 0`` common to all joints (scaling, not clipping per
joint), and ``a_b``, ``a_r`` have the sign of ``a*`` joint by joint (``v*``
and ``clip(q')`` both lie in ``[v_lo, v_hi]``), so the *commanded
acceleration* ``M^-1 (tau - G) = s1 a_b + s2 a_r`` has the sign of ``a*``
joint by joint (measured: one common scale on ``a*`` let a joint far from
its bound take the torque that a joint 1 mrad from its bound needed to
brake, and the latter crossed). For a joint outside (or at) its velocity bound,
``q' > vhi >= v_hi >= v*``, so ``a* < 0`` (mirror below; the one exception
by design: a joint outside its position *bound* coming back inside the
braking curve may exceed its velocity bound on the inward side, and is
braked to it as it re-enters). For a joint
outside its position box that is not already coming back (``q > phi_m``,
``q' >= 0``): ``v* < 0 <= q'`` so ``a* < 0``. ``s1 > 0`` whenever gravity
is inside the limits with room (``|G_i| < L_i``); then the commanded
acceleration points inward. The acceleration the arm gets is ``s1 a_b + s2 a_r +
M^-1 (d - C q')``: inward as well as long as the torque left after ``G``
(``L_i - |G_i|``) covers the disturbance bound and ``C q'``, which is the
assumption under which any bounded-torque recovery works (the tests check
the commanded acceleration's sign per joint, and the plant's return).

Bound the torque allows. With ``L`` the limit and ``g_max`` the largest
gravity load, the joint can decelerate at about ``(L - g_max - |d|) /
M_ii``: for the paper's arm (lc = 0.5) joint 1 ``(60 - 23 - 1) / 3.15 ~ 11
rad/s^2``; :func:`braking_decel` computes it per joint and keeps 0.7 of it
(8.0, 31.6 rad/s^2 for the paper's arm) for the coupling. A joint at speed ``v`` and distance ``x`` outside needs
about ``v / alpha + x / v_ret + v_ret / (2 alpha)`` to come back, with
``v_ret`` the return speed of the braking curve (``supervised.py`` reports
the measured times).

References
----------
[1] Lou, Wen, Shavetov, Mathematics 13(15) 2336, 2025, eqs. 3, 7; Assumption 3.
[2] M. Takegaki, S. Arimoto, "A new feedback method for dynamic control of
    manipulators", J. Dyn. Sys. Meas. Control 103(2), 1981.
[3] R. Kelly, "PD control with desired gravity compensation of robotic
    manipulators: a review", Int. J. Robotics Research 16(5), 1997.
[4] A. Zavala-Rio, V. Santibanez, "A natural saturating extension of the PD-
    with-desired-gravity-compensation control of robot manipulators with
    bounded inputs", IEEE Trans. Robotics 23(2), 2007.
[5] A. Del Prete, "Joint position and velocity bounds in discrete-time
    acceleration/torque control of robot manipulators", IEEE RA-L 3(1), 2018.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from arm_scenario import model as _model
from arm_scenario.signals import SAMPLE_FIELDS, SampleRow

__all__ = ["RecoveryGains", "RecoveryOutput", "shrunk_bounds", "recovery_torque", "joint_recovery", "torque_scale", "braking_decel", "viable"]


@dataclass(frozen=True)
class RecoveryGains:
    """Parameters of the recovery law (module doc).

    Attributes
    ----------
    kp : float
        Position-loop gain [1/s].
    kv : float
        Velocity-loop gain [1/s].
    alpha : float or tuple of float
        Deceleration of the braking curve [rad/s^2], one for all joints or
        one per joint (keep it below what the torque left after gravity
        gives, module doc).
    margin : float
        Shrink of every bound toward its centre, as a fraction of its width
        (the box the law aims into; > the supervisor's hand-over margin).
    settle : float
        ``settled`` tolerance (fraction of the widths): the hand-over waits for it.
    """

    kp: float = 4.0
    kv: float = 100.0
    alpha: float = 8.0
    margin: float = 0.1
    settle: float = 0.05

    def __post_init__(self):
        for name in ("kp", "kv", "alpha"):
            v = np.asarray(getattr(self, name), dtype=float)
            if v.ndim > 1 or not np.all(np.isfinite(v) & (v > 0)):
                raise ValueError(f"recovery.{name}: must be a positive number (alpha: or one per joint), "
                                 f"got {getattr(self, name)!r}")
        if not (0.0 <= self.margin < 0.5):
            raise ValueError(f"recovery.margin: must be in [0, 0.5), got {self.margin!r}")


@dataclass
class RecoveryOutput:
    """One evaluation: ``tau`` (the torque), ``v_star`` (velocity set-point), ``a_star`` (the
    acceleration the velocity loop asks for), ``a_cmd`` (what the torque commands after
    gravity, ``s1 a_b + s2 a_r``), ``scale`` (``(...,)``: the smaller of ``s1, s2``), ``target`` (the clipped reference),
    ``settled`` (``(...,)``: every joint within ``settle`` of its target, as a fraction of the
    position width, and within ``settle`` of the velocity width of ``v*``). Arrays ``(..., n)``."""

    tau: np.ndarray
    v_star: np.ndarray
    a_star: np.ndarray
    a_cmd: np.ndarray
    scale: np.ndarray
    target: np.ndarray
    settled: np.ndarray


def shrunk_bounds(lo, hi, margin):
    """``(lo + m w, hi - m w)`` with ``w = hi - lo`` (arrays ``(..., n)``)."""
    lo = np.asarray(lo, dtype=float)
    hi = np.asarray(hi, dtype=float)
    w = hi - lo
    return lo + margin * w, hi - margin * w


def torque_scale(g, b, limit):
    """Largest ``s`` in ``[0, 1]`` with ``|g_i + s b_i| <= L_i`` for every joint ``i`` (``(..., n)`` -> ``(...)``).

    ``s = 0`` where gravity alone exceeds a limit (then the caller clips ``g``).
    """
    g = np.asarray(g, dtype=float)
    b = np.asarray(b, dtype=float)
    L = np.broadcast_to(np.asarray(limit, dtype=float), g.shape)
    with np.errstate(divide="ignore", invalid="ignore"):
        room = np.where(b > 0, L - g, L + g)                       # torque left in the direction of b
        s_i = np.where(np.abs(b) > 0, room / np.abs(b), np.inf)
    s = np.min(s_i, axis=-1)
    return np.clip(np.nan_to_num(s, nan=0.0, posinf=1.0), 0.0, 1.0)


def _sel(c, a, b):
    """``a`` where ``c`` else ``b``: a Python ``if`` on floats, ``np.where`` on arrays."""
    return (a if c else b) if type(c) is bool else np.where(c, a, b)


def _mn(a, b):
    return (a if a < b else b) if type(a) is float and type(b) is float else np.minimum(a, b)


def _mx(a, b):
    return (a if a > b else b) if type(a) is float and type(b) is float else np.maximum(a, b)


def _sqrt(x):
    return math.sqrt(x) if type(x) is float else np.sqrt(x)


def joint_recovery(q, dq, yd, yd_dot, pos_lo, pos_hi, dlo, dhi, vel_lo, vel_hi, kp, kv, alpha, margin, settle):
    """The element-wise part of the recovery law (module doc), one joint's floats or ``(..., n)`` arrays.

    Returns ``(v_star, a_star, a_brake, target, near)``: the velocity set-point, the
    velocity loop's acceleration, its braking part, the clipped reference and whether
    the joint is within ``settle`` of its target and of ``v*`` (fractions of the widths).
    """
    wp, wv = pos_hi - pos_lo, vel_hi - vel_lo
    plo, phi = pos_lo + margin * wp, pos_hi - margin * wp
    vlo, vhi = vel_lo + margin * wv, vel_hi - margin * wv
    target = _mn(_mx(yd, plo), phi)
    r_dot = _sel(yd > phi, dhi, _sel(yd < plo, dlo, yd_dot))
    r_dot = _mn(_mx(r_dot, vlo), vhi)
    v = r_dot - kp * (q - target)
    above, below = q > phi, q < plo
    v = _sel(above, _mn(v, -kp * (q - phi)), v)
    v = _sel(below, _mx(v, kp * (plo - q)), v)
    # braking curve (viability, [5]): inside the box toward a side, outside back in with the bound's speed
    # outside the box: stop moving out (v_hi <= 0); near or past the true bound, also keep up with
    # the bound's own rate along the braking curve
    # (at alpha / 4 there: the first-order velocity loop lags a curve drawn at the full alpha;
    # measured on starts 7 mm from a bound rising at 0.5 rad/s)
    ab = 0.25 * alpha
    v_hi = _sel(above, _mn(0.0, dhi + _sqrt(2.0 * ab * _mx(pos_hi - q, 0.0))),
                _mn(vhi, dhi + _sqrt(2.0 * alpha * _mx(phi - q, 0.0))))
    v_lo = _sel(below, _mx(0.0, dlo - _sqrt(2.0 * ab * _mx(q - pos_lo, 0.0))),
                _mx(vlo, dlo - _sqrt(2.0 * alpha * _mx(q - plo, 0.0))))
    v_lo = _sel(above, -_sqrt(_mn(vlo, 0.0) ** 2 + 2.0 * alpha * _mx(q - pos_hi, 0.0)), v_lo)
    v_hi = _sel(below, _sqrt(_mx(vhi, 0.0) ** 2 + 2.0 * alpha * _mx(pos_lo - q, 0.0)), v_hi)
    # above: v < 0 already, so the clip keeps v* < 0 whatever v_hi; below: mirrored
    v_star = _mn(_mx(v, v_lo), v_hi)
    a_star = kv * (v_star - dq)
    # priority: first the braking of velocities beyond the braking curve, then the rest
    a_brake = kv * (_mn(_mx(dq, v_lo), v_hi) - dq)
    near = (abs(q - target) <= settle * wp) & (abs(dq - v_star) <= settle * wv)
    return v_star, a_star, a_brake, target, near


_RECOVERY_FIELDS = ("yd", "yd_dot", "pos_lo", "pos_hi", "pos_dlo", "pos_dhi", "vel_lo", "vel_hi")
_RECOVERY_INDEX = tuple(SAMPLE_FIELDS.index(f) for f in _RECOVERY_FIELDS)


def recovery_torque(q, dq, sample, model, limit, gains: RecoveryGains = RecoveryGains(),
                    mass_matrix=None, gravity=None) -> RecoveryOutput:
    """The recovery torque at one state (module doc), batched over leading axes.

    Parameters
    ----------
    q, dq : array_like ``(..., n)``
        Measured positions [rad] and velocities [rad/s] (any values, finite).
    sample : Sample or SampleRow-like
        The time signals at ``t``: ``yd, yd_dot, pos_lo, pos_hi, pos_dlo, pos_dhi,
        vel_lo, vel_hi`` (``(n,)`` or ``(..., n)``).
    model : ArmModel
        The controller's model (``M`` and ``G``, module doc).
    limit : array_like ``(n,)``
        Torque limit per joint [N m] (``|tau_i| <= limit_i`` always holds).
    gains : RecoveryGains
    mass_matrix, gravity : callable, optional
        ``(model, q) -> (..., n, n)`` and ``(model, q) -> (..., n)``; default
        :mod:`arm_scenario.model`'s.

    Returns
    -------
    RecoveryOutput
        One run given as lists of finite floats with a
        :class:`~arm_scenario.signals.SampleRow` (the node's 1 kHz path) is
        evaluated joint by joint in Python floats by the same
        :func:`joint_recovery`; its fields are then lists (``scale`` and
        ``settled`` plain numbers).
    """
    mass_matrix = mass_matrix or _model.mass_matrix
    gravity = gravity or _model.gravity
    if type(q) is list and type(dq) is list and type(sample) is SampleRow and math.isfinite(sum(q) + sum(dq)):
        return _recovery_one(q, dq, sample, model, limit, gains, mass_matrix, gravity)
    q = np.asarray(q, dtype=float)
    dq = np.asarray(dq, dtype=float)
    cols = [np.asarray(getattr(sample, name), dtype=float) for name in _RECOVERY_FIELDS]
    v_star, a_star, a_brake, target, near = joint_recovery(q, dq, *cols, gains.kp, gains.kv,
                                                           np.asarray(gains.alpha, dtype=float),
                                                           gains.margin, gains.settle)
    a_rest = a_star - a_brake
    M = mass_matrix(model, q)
    G = gravity(model, q)
    L = np.broadcast_to(np.asarray(limit, dtype=float), G.shape)
    b1 = np.einsum("...ij,...j->...i", M, a_brake)
    s1 = torque_scale(G, b1, L)
    g1 = G + s1[..., None] * b1
    b2 = np.einsum("...ij,...j->...i", M, a_rest)
    s2 = torque_scale(g1, b2, L)
    tau = np.clip(g1 + s2[..., None] * b2, -L, L)
    a_cmd = s1[..., None] * a_brake + s2[..., None] * a_rest
    return RecoveryOutput(tau=tau, v_star=v_star, a_star=a_star, a_cmd=a_cmd, scale=np.minimum(s1, s2),
                          target=target, settled=np.all(near, axis=-1))


def _scale_one(g, b, limit) -> float:
    """:func:`torque_scale` of one run in floats."""
    s = 1.0
    for gi, bi, L in zip(g, b, limit):
        if bi != 0.0:
            s = min(s, ((L - gi) if bi > 0 else (L + gi)) / abs(bi))
    return s if s > 0.0 else 0.0


def _recovery_one(q, dq, sample, model, limit, gains, mass_matrix, gravity) -> RecoveryOutput:
    """:func:`recovery_torque` of one run on floats (joint by joint through :func:`joint_recovery`)."""
    n = len(q)
    alpha = gains.alpha
    alphas = [float(alpha)] * n if not isinstance(alpha, (tuple, list)) else [float(a) for a in alpha]
    cols = sample.columns
    rows = zip(q, dq, *(cols[k] for k in _RECOVERY_INDEX), alphas)
    per = [joint_recovery(float(a), float(b), *map(float, r[:-1]), gains.kp, gains.kv, r[-1], gains.margin,
                          gains.settle) for a, b, *r in rows]
    v_star, a_star, a_brake, target, near = (list(x) for x in zip(*per))
    a_rest = [x - y for x, y in zip(a_star, a_brake)]
    M = mass_matrix(model, np.array(q)).tolist()
    G = gravity(model, np.array(q)).tolist()
    L = [float(x) for x in np.broadcast_to(np.asarray(limit, dtype=float), (n,))]
    b1 = [sum(m * a for m, a in zip(row, a_brake)) for row in M]
    s1 = _scale_one(G, b1, L)
    g1 = [g + s1 * b for g, b in zip(G, b1)]
    b2 = [sum(m * a for m, a in zip(row, a_rest)) for row in M]
    s2 = _scale_one(g1, b2, L)
    tau = [min(max(g + s2 * b, -lim), lim) for g, b, lim in zip(g1, b2, L)]
    a_cmd = [s1 * x + s2 * y for x, y in zip(a_brake, a_rest)]
    return RecoveryOutput(tau=tau, v_star=v_star, a_star=a_star, a_cmd=a_cmd, scale=min(s1, s2), target=target,
                          settled=all(near))


def braking_decel(model, limit, d_max=0.0, kappa=0.7, samples=4096, seed=0, mass_matrix=None, gravity=None):
    """Per-joint deceleration the torque limit leaves after gravity: the braking curve's ``alpha``.

    Joint ``i`` braking alone at ``a`` needs the torque column ``M[:, i] a`` on
    top of ``G``, so ``a_i <= min_j (L_j - |G_j| - d_j) / |M_ji|``, taken at
    the worst ``q`` over ``samples`` positions in ``[-pi, pi]^n``; ``kappa``
    keeps room for the other joints and the Coriolis terms. The paper's arm
    (lc = 0.5, [60, 30] N m, ``|d| <= 0.86``) gives about ``(8.0, 31)`` rad/s^2.
    """
    mass_matrix = mass_matrix or _model.mass_matrix
    gravity = gravity or _model.gravity
    L = np.asarray(limit, dtype=float)
    n = L.shape[-1]
    q = np.random.default_rng(seed).uniform(-np.pi, np.pi, (samples, n))
    room = L - np.max(np.abs(gravity(model, q)), axis=0) - np.broadcast_to(np.asarray(d_max, float), (n,))
    M = np.max(np.abs(mass_matrix(model, q)), axis=0)                       # (n, n): worst |M_ji|
    with np.errstate(divide="ignore"):
        per = np.where(M > 0, room[:, None] / M, np.inf)                    # [j, i]
    return kappa * np.maximum(np.min(per, axis=0), 0.0)


def viable(q, dq, sample, a_cap):
    """Whether a state can still be kept inside its position bounds by braking at ``a_cap`` (``(..., n)`` -> ``(...)``).

    Per joint and side, the velocity relative to the moving bound must be
    brakeable over the distance left: ``hi - q > (q' - hi')^2 / (2 a_cap)`` when
    ``q' > hi'`` (mirror below). A start that fails it crosses its bound
    whatever the controller does, up to the coupling between the joints
    (``a_cap``: :func:`braking_decel` with ``kappa = 1``, the physical room).
    """
    q, dq = np.asarray(q, dtype=float), np.asarray(dq, dtype=float)
    f = lambda name: np.asarray(getattr(sample, name), dtype=float)   # noqa: E731
    a = np.asarray(a_cap, dtype=float)
    up = np.maximum(dq - f("pos_dhi"), 0.0)
    down = np.maximum(f("pos_dlo") - dq, 0.0)
    ok = (f("pos_hi") - q > up ** 2 / (2.0 * a)) & (q - f("pos_lo") > down ** 2 / (2.0 * a))
    return np.all(ok, axis=-1)
