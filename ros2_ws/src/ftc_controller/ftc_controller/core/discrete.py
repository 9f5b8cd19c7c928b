"""Discrete-time aids of the ``robust_1khz`` preset (issue 7; ``docs/robust_preset.md``).

The law of [1] is designed in continuous time. Run once per control period
``dt`` with the torque held, two of its loops need care; the two functions
here are the options of :mod:`.law` that give it (each off by default, so
the ``paper`` preset is the printed law).

**The command filter's boundary layer** (eq. 15). With ``u = a - a_d``, eq.
16 makes ``a`` depend on the measured velocity ``x2`` through ``eps2`` and
``eps_e'``: ``da/dx2 = 1/J2 - 1/(J1 Je)``. Eq. 17 sets ``x2' = J2 a_d' +
...`` with ``a_d' = u / omega``. Together::

    u' = -(J2 / (J1 Je omega)) u + (slow terms)

a mode of rate ``lambda = J2 / (J1 Je omega)``, not ``1 / omega``: the
plant's own gain ``1/(J1 Je)`` multiplies the filter. In continuous time
it is the fast boundary layer of Remark 11; sampled at ``dt`` with the
torque held it is ``u_{k+1} = u_k - lambda dt u_{k-d}`` (``d`` the steps of
delay), which diverges once ``lambda dt > 2`` (``d = 0``), ``> 1``
(``d = 1``). With the paper's ``omega = 0.01`` and the tracking bound at
``+-0.1`` (``Je = 0.05``, ``J1 ~ 0.25``, ``J2 ~ 0.5``) ``lambda dt ~ 4`` at
1 kHz. :func:`filter_time_constant` stretches ``omega`` just enough that
``lambda dt <= kappa``:

    omega_k = max(omega, J2 dt / (kappa J1 Je))

The sampled mode alone has its largest pole at 0.85, 0.82, 0.67, 0.80, 0.88
for ``kappa = 0.15`` and 0 ... 4 steps of delay (0.75, 0.50, 0.77, 0.89, 0.95
for ``kappa = 0.25``); the ``robust_1khz`` preset uses 0.15, measured to keep
every bound up to three steps of delay (``docs/robust_preset.md``).

**Torque saturation seen by the observer** (eq. 6). The observer integrates
``M^-1 tau``; if the actuator clips ``tau`` and the observer integrates the
unclipped one, ``D_hat`` absorbs the difference as a "disturbance" and
feeds it back (windup). :func:`saturate` clips the torque inside the law
and returns the ``M^-1 tau`` the observer should integrate instead.

**The interval the observer integrates over** (eq. 6). ``D_hat = gamma (x2
- xi)`` compares the measured velocity with ``xi``, integrated by forward
Euler over the nominal period. When a measurement goes unanswered (the
controller was late and only the newest JointState is kept) the next one
is ``h = n dt`` later: ``x2`` has moved for ``h`` but ``xi`` for ``dt``, and
``D_hat`` jumps by ``gamma (h - dt) xi'``, straight into the torque (27 ms of
that, measured through ROS on a loaded machine, drove ``q1'`` through its
bound). :func:`elapsed_correction` adds the missing ``(h - dt) xi'`` with
the rate of the last step, so ``xi`` is the Euler integral over the real
interval.

References
----------
[1] Lou, Wen, Shavetov, Mathematics 13(15) 2336, 2025, eqs. 6, 15-17, Remark 11.
"""

from __future__ import annotations

import numpy as np

__all__ = ["filter_time_constant", "boundary_layer_rate", "saturate", "minv2", "applied_correction",
           "elapsed_correction", "MAX_GAP_S"]

#: Longest interval the observer is integrated over at once [s]; a longer gap is a stall.
MAX_GAP_S = 0.1


def boundary_layer_rate(omega, J1, J2, inv_je=1.0):
    """Rate ``lambda = J2 / (J1 Je omega)`` [1/s] of the command filter's fast mode (eqs. 15-17).

    Parameters
    ----------
    omega : float or array_like
        Filter time constant of eq. 15 [s].
    J1, J2 : float or array_like
        Jacobians ``dPhi/deps`` of the position and velocity maps (eq. 7) at
        the current state.
    inv_je : float or array_like
        ``1/Je`` as the law uses it (after any cap; 1 for the identity map
        of NPCSC).
    """
    return J2 * inv_je / (J1 * omega)


def filter_time_constant(omega, J1, J2, inv_je, dt, kappa):
    """Eq. 15's time constant, stretched so that the fast mode keeps ``lambda dt <= kappa``.

    ``omega_k = max(omega, J2 dt inv_je / (kappa J1))`` (module doc). Floats
    in, float out (the single-run fast path); arrays broadcast.

    Parameters
    ----------
    omega : float or array_like
        The preset's (smallest) time constant [s].
    J1, J2, inv_je : float or array_like
        As in :func:`boundary_layer_rate`.
    dt : float
        Control period [s].
    kappa : float or array_like
        Target ``lambda dt`` of the sampled mode, ``> 0``.
    """
    stretched = J2 * dt * inv_je / (kappa * J1)
    if type(stretched) is float and type(omega) is float:
        return omega if omega >= stretched else stretched
    return np.maximum(omega, stretched)


def saturate(tau, limit, m11, m12, m22):
    """Clip ``tau`` to ``+-limit`` per joint; return it and ``M^-1`` of it (eqs. 6, 17).

    Parameters
    ----------
    tau : list of two floats or arrays
        The law's torque per joint.
    limit : sequence of two floats
        Actuator limit per joint [N m] (``inf``: no limit on that joint).
    m11, m12, m22 : floats or arrays
        Entries of the controller's ``M(q)`` (Assumption 3).

    Returns
    -------
    tau_sat : list
        ``[clip(tau_1), clip(tau_2)]``.
    minv_tau : list
        ``M^-1 tau_sat`` (closed-form 2 x 2), what the observer integrates.
    clipped : bool or ndarray of bool
        True where a joint's torque was clipped.
    """
    t1, t2 = tau
    l1, l2 = float(limit[0]), float(limit[1])
    if type(t1) is float and type(t2) is float:
        s1 = -l1 if t1 < -l1 else (l1 if t1 > l1 else t1)
        s2 = -l2 if t2 < -l2 else (l2 if t2 > l2 else t2)
        clipped = s1 != t1 or s2 != t2
    else:
        s1 = np.clip(t1, -l1, l1)
        s2 = np.clip(t2, -l2, l2)
        clipped = (s1 != t1) | (s2 != t2)
    return [s1, s2], minv2(m11, m12, m22, s1, s2), clipped


def minv2(m11, m12, m22, t1, t2):
    """``M^-1 [t1, t2]`` for the symmetric 2 x 2 ``M`` (closed form; floats or arrays)."""
    det = m11 * m22 - m12 * m12
    return [(m22 * t1 - m12 * t2) / det, (m11 * t2 - m12 * t1) / det]


def applied_correction(xi, applied, tau_prev, m_prev, elapsed, dt):
    """Eq. 6's state re-integrated with the torque the plant reports as applied.

    The observer advanced ``xi`` over the last interval with ``M^-1 tau_prev``
    (the law's own, clipped torque). When the plant reports that ``applied``
    acted instead (``JointState.effort``: after the actuator's saturation, a
    command timeout, or a command that arrived after the step began), the
    difference is added back: ``xi + h M(q_prev)^-1 (applied - tau_prev)``,
    ``h = min(elapsed, dt)``, the one step the report covers.
    With a command that arrived in time ``applied == tau_prev`` and nothing
    changes (exactly: the torque travels as the same doubles).

    Parameters
    ----------
    xi : list of floats or array_like ``(..., n)``
        Observer state at the new measurement (after any elapsed-time correction).
    applied, tau_prev : list of floats or array_like ``(..., n)``
        Reported and assumed torque over the interval [N m].
    m_prev : sequence ``(m11, m12, m22)`` (floats or arrays ``(...)``)
        The controller's ``M(q)`` at the step that assumed ``tau_prev``.
    elapsed, dt : float
        Time since the measurement that assumed ``tau_prev`` and the control period [s].
        ``JointState.effort`` reports the torque of the last simulator step only;
        after a gap of several steps the earlier ones are unknown (most likely the
        held command the observer assumed), and integrating the last step's
        difference over the whole gap counted e.g. 1 ms of zero torque 50 times
        after a 50 ms stall (docs/timing_model.md, stall sweep).
    """
    h = min(max(float(elapsed), 0.0), dt)
    m11, m12, m22 = m_prev
    if type(xi) is list:
        d1, d2 = minv2(m11, m12, m22, applied[0] - tau_prev[0], applied[1] - tau_prev[1])
        return [xi[0] + h * d1, xi[1] + h * d2]
    applied = np.asarray(applied, dtype=float)
    tau_prev = np.asarray(tau_prev, dtype=float)
    d1, d2 = minv2(m11, m12, m22, applied[..., 0] - tau_prev[..., 0], applied[..., 1] - tau_prev[..., 1])
    return np.asarray(xi, dtype=float) + h * np.stack(np.broadcast_arrays(d1, d2), axis=-1)


def elapsed_correction(xi, xi_rate, h, dt, max_gap=MAX_GAP_S):
    """``xi + (h - dt) xi_rate``: eq. 6's state integrated over the interval ``h`` that elapsed.

    Parameters
    ----------
    xi : array_like or list of floats
        The observer state one nominal period ``dt`` after the last answered measurement
        (lists in, list out: the single-run fast path).
    xi_rate : array_like
        The rate ``xi'`` of eq. 6 used then.
    h : float
        Time between the last answered measurement and this one [s]; clipped to
        ``[0, max_gap]`` (a stamp that does not advance adds nothing; a stall longer
        than ``max_gap`` is integrated over ``max_gap`` only).
    dt : float
        The nominal control period [s].
    """
    h = min(max(float(h), 0.0), float(max_gap))
    if h == dt:
        return xi
    if type(xi) is list and type(xi_rate) is list:    # the single-run fast path: floats
        c = h - dt
        return [x + c * r for x, r in zip(xi, xi_rate)]
    return np.asarray(xi, dtype=float) + (h - dt) * np.asarray(xi_rate, dtype=float)
