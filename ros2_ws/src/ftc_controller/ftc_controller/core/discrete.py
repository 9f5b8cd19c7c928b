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

import functools
import operator

import numpy as np

from arm_scenario.model import mass_solve

from .per_joint import per_joint

__all__ = ["filter_time_constant", "boundary_layer_rate", "saturate", "applied_correction",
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


def saturate(tau, limit, M):
    """Clip ``tau`` to ``+-limit`` per joint; return it and ``M^-1`` of it (eqs. 6, 17).

    Parameters
    ----------
    tau : list of n floats (one run, with ``M`` as lists) or array_like ``(..., n)``
        The law's torque per joint.
    limit : sequence of n floats
        Actuator limit per joint [N m] (``inf``: no limit on that joint).
    M : list of rows of floats (one run) or ndarray ``(..., n, n)``
        The controller's ``M(q)`` (Assumption 3).

    Returns
    -------
    tau_sat : list (one run: ``tau`` and ``M`` lists) or ndarray ``(..., n)``
        The clipped torque.
    minv_tau : list or ndarray ``(..., n)``
        ``M^-1 tau_sat`` (``arm_scenario.model.mass_solve``), what the observer integrates.
    clipped : list or ndarray of bool ``(..., n)``
        True where a joint's torque was clipped.
    """
    limit = limit if type(limit) is tuple else tuple(float(v) for v in limit)
    if type(tau) is list and type(M) is list:               # one run: floats (M as its rows)
        # min(max(x, -hi), hi) per joint, as np.minimum(np.maximum(..)) (nan stays nan)
        tau_sat = list(map(min, map(max, tau, map(operator.neg, limit)), limit))
        clipped = list(map(operator.ne, tau_sat, tau))
    else:
        tau = np.asarray(tau, dtype=float)
        lo, hi = _bounds(limit)
        tau_sat = np.minimum(np.maximum(tau, lo), hi)      # np.clip, without its overhead
        clipped = tau_sat != tau
    return tau_sat, mass_solve(M, tau_sat), clipped


@functools.lru_cache(maxsize=64)
def _bounds(limit):
    hi = np.array(limit)
    hi.setflags(write=False)
    lo = -hi
    lo.setflags(write=False)
    return lo, hi


def applied_correction(xi, applied, tau_prev, M_prev, elapsed, dt):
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
    xi : list of floats (one run) or array_like ``(..., n)``
        Observer state at the new measurement (after any elapsed-time correction).
    applied, tau_prev : lists of floats (one run) or array_like ``(..., n)``
        Reported and assumed torque over the interval [N m].
    M_prev : list of rows of floats (one run) or ndarray ``(..., n, n)``
        The controller's ``M(q)`` at the step that assumed ``tau_prev``.
    elapsed, dt : float
        Time since the measurement that assumed ``tau_prev`` and the control period [s].
        ``JointState.effort`` reports the torque of the last simulator step only;
        after a gap of several steps the earlier ones are unknown (most likely the
        held command the observer assumed), and integrating the last step's
        difference over the whole gap counted e.g. 1 ms of zero torque 50 times
        after a 50 ms stall (docs/timing_model.md, stall sweep).
    """
    if type(applied) is list and type(tau_prev) is not list and np.ndim(tau_prev) == 1:
        tau_prev = tau_prev.tolist()
    if type(applied) is list and type(tau_prev) is list:
        if applied == tau_prev:
            return xi                       # the command acted as sent (the node's usual step): + 0
        if type(xi) is not list or type(M_prev) is not list:
            return applied_correction(np.asarray(xi, dtype=float), np.array(applied, dtype=float),
                                      np.array(tau_prev), M_prev, elapsed, dt)
    else:
        xi = np.asarray(xi, dtype=float)
        applied = np.asarray(applied, dtype=float)
        tau_prev = np.asarray(tau_prev, dtype=float)
    h = min(max(float(elapsed), 0.0), dt)
    diff = per_joint(operator.sub, applied, tau_prev)
    return per_joint(lambda x, c: x + h * c, xi, mass_solve(M_prev, diff))


def elapsed_correction(xi, xi_rate, h, dt, max_gap=MAX_GAP_S):
    """``xi + (h - dt) xi_rate``: eq. 6's state integrated over the interval ``h`` that elapsed.

    Parameters
    ----------
    xi : list of floats (one run) or array_like ``(..., n)``
        The observer state one nominal period ``dt`` after the last answered measurement.
    xi_rate : list of floats (with a list ``xi``) or array_like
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
    c = h - dt
    if type(xi) is not list or type(xi_rate) is not list:
        xi, xi_rate = np.asarray(xi, dtype=float), np.asarray(xi_rate, dtype=float)
    return per_joint(lambda x, r: x + c * r, xi, xi_rate)
