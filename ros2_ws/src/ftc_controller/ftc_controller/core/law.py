"""The control law of [1], eqs. 8-18, as one pure step function.

``step(t, q, dq, state, config) -> (tau, next_state, diag)`` (decoded in
control_law.md sections 4-5; the baseline NPCSC of section 6)::

    eps1 = Phi1^-1(q),  eps_r = Phi1^-1(y_d),  eps2 = Phi2^-1(q')          (eq. 7)
    eps1' = (q' - Phi1_t) / J1,  eps_r' = (y_d' - Phi1_t(eps_r)) / J1(eps_r) (eq. 8)
    e1 = eps1 - eps_r                                                     (eq. 9)
    eps_e = Phie^-1(e1),  eps_e' = (eps1' - eps_r' - Phie_t) / Je
    e2 = eps2 - a_d,  v1 = eps_e - zeta1,  v2 = e2 - zeta2                (eqs. 10-12)
    a = -k2 eps_e - eps_e' + eps2                                         (eq. 16)
    a_d' = (a - a_d) / omega                                              (eq. 15)
    tau = M (-W_hat^T phi - D_hat + Phi2_t + J2 (a_d' - v1 - k4 e2))     (eq. 17)
    zeta1' = -k2 zeta1 + zeta2 + (a_d - a) + k3 sig(v1)^p                 (eq. 13)
    zeta2' = -k4 zeta2 + k5 sig(v2)^p                                     (eq. 14)
    xi' = W_hat^T phi + M^-1 tau + D_hat + (k1/gamma) sig(D_hat)^p        (eq. 6)
    w_hat_i' = eta (v2_i / J2_i phi - k6 w_hat_i - k7 sig(w_hat_i)^p)     (eq. 18)

NPCSC (control_law.md section 6, reconstructed): ``k1 = k3 = k5 = k7 = 0``,
``D_hat = 0`` and ``eps_e = e1`` (identity tracking map, ``Je = 1``,
``Phie_t = 0``): the same position/velocity maps, command filter and RBF
network, no observer, no finite-time terms, no prescribed tracking bound.

Discretisation (``paper`` preset): the states ``W_hat, xi, zeta1, zeta2,
a_d`` advance by forward Euler over the control period ``dt`` from the
right-hand sides at the current step; the returned torque is to be held
over the period. The options of :mod:`.presets` change that where a key
says so. Every map margin is floored (:func:`.mapping.invert`); ``diag
["floored"]`` says when one was.

A leading batch axis runs many scenarios at once: ``q``, ``dq`` of shape
``(..., n)``, the state with the same leading axes, gains either floats or
arrays of the batch shape (per-run gains). A single run with float gains
takes a fast path in plain float arithmetic (the 2 x 2 algebra in closed
form); both paths compute the same numbers (a test checks it).

References
----------
[1] Lou, Wen, Shavetov, Mathematics 13(15) 2336, 2025, eqs. 6-18.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from operator import itemgetter

import numpy as np

from .discrete import applied_correction, elapsed_correction, filter_time_constant, saturate
from .gain_specs import checked_gains, checked_options
from .mapping import _invert
from arm_scenario.model import ArmModel
from .observer import estimate, initial_xi, sig, xi_rate
from .presets import GAIN_NAMES, OPTION_DEFAULTS, OPTIONS, preset as _preset
from .rbf import RBFLayout, _features_aug, features
from arm_scenario.signals import SAMPLE_FIELDS, SampleRow

__all__ = ["LAWS", "SAMPLE_FIELDS", "DIAG_JOINT_FIELDS", "LawConfig", "ControllerState", "SampleRow", "StepDiag",
           "make_config", "init_state", "step", "sig"]

#: The two laws: the paper's NPFTCSC and the reconstructed baseline NPCSC.
LAWS = ("npftcsc", "npcsc")

#: Gains that NPCSC sets to zero (control_law.md section 6).
NPCSC_ZERO_GAINS = ("k1", "k3", "k5", "k7")

#: Per-joint diagnostics the step computes (names of ``ftc_msgs_py.layouts.DIAGNOSTIC_FIELDS``).
DIAG_JOINT_FIELDS = ("q", "dq", "yd", "yd_dot", "pos_lo", "pos_hi", "vel_lo", "vel_hi", "trk_lo", "trk_hi",
                     "eps1", "eps2", "eps_r", "e1", "eps_e", "e2", "v1", "v2", "zeta1", "zeta2",
                     "a", "a_d", "D_hat", "Wphi", "tau_cmd")

_DIAG_INDEX = {name: k for k, name in enumerate(DIAG_JOINT_FIELDS)}

#: Indices in SAMPLE_FIELDS of the sample values that go into the diagnostics.
_SAMPLE_DIAG = (0, 1, 2, 3, 6, 7, 10, 11)
_sample_diag = itemgetter(*_SAMPLE_DIAG)

_N = 2  # joints of the two-link model of Section 4 (ArmModel)


@dataclass(frozen=True)
class LawConfig:
    """Everything the step needs besides the state (build it with :func:`make_config`).

    ``gains``: ``{name: float or ndarray}`` for every name of
    :data:`.presets.GAIN_NAMES` (arrays: one value per run of a batch);
    ``options``: ``{key: value}`` for every key of :data:`.presets.OPTIONS`;
    ``signals``: the scenario's ``TimeSignals`` (``sample(t) -> Sample``);
    ``dt``: control period [s]; ``model``: the controller's model (only
    ``M`` is used, Assumption 3).
    """

    law: str
    gains: dict
    model: ArmModel
    rbf: RBFLayout
    signals: object
    dt: float
    options: dict = field(default_factory=lambda: dict(OPTION_DEFAULTS))
    preset: str = "paper"
    _fast: bool = field(init=False, repr=False, compare=False)

    def __post_init__(self):
        if self.law not in LAWS:
            raise ValueError(f"law: must be one of {', '.join(LAWS)}, got {self.law!r}")
        dt = self.dt
        if not isinstance(dt, (int, float)) or isinstance(dt, bool) or not (math.isfinite(dt) and dt > 0):
            raise ValueError(f"dt: the control period must be a positive finite number, got {dt!r}")
        object.__setattr__(self, "dt", float(dt))
        object.__setattr__(self, "gains", checked_gains(self.gains))
        object.__setattr__(self, "options", checked_options(self.options))
        if not isinstance(self.rbf, RBFLayout) or self.rbf.dim != 2 * _N:
            raise ValueError(f"rbf: need an RBFLayout with centres of dimension {2 * _N} (Z = [q, dq])")
        object.__setattr__(self, "_fast", all(type(v) is float for v in self.gains.values()))

    @property
    def ftc(self) -> bool:
        """True for NPFTCSC (observer, finite-time terms, tracking map)."""
        return self.law == "npftcsc"

    @property
    def tracking_map(self) -> bool:
        """True when ``eps_e = Phie^-1(e1)``: NPFTCSC unless the option ``tracking_map`` is off."""
        return self.ftc and bool(self.options["tracking_map"])


@dataclass
class ControllerState:
    """The law's adaptive states (explicit: they go in and out of :func:`step`).

    ``W_hat`` ``(..., l, n)`` (column i = w_hat_i, eq. 18), ``xi`` (eq. 6),
    ``zeta1``, ``zeta2`` (eqs. 13-14), ``a_d`` (eq. 15), each ``(..., n)``.
    ``t`` and ``xi_rate``: the time of the measurement the state was advanced
    from and the observer's rate then (set by :func:`step`, ``None`` after
    :func:`init_state`); the option ``elapsed_dt`` uses them. ``tau_prev``
    ``(..., n)`` and ``m_prev`` ``(..., 3)`` (``m11, m12, m22``): the torque
    the law assumed for the interval after that measurement and its ``M(q)``
    (set by :func:`step` under the option ``applied_torque``).
    :func:`step` never writes into the arrays of a state it is given (a next
    state may share an unchanged array with its predecessor).
    """

    W_hat: np.ndarray
    xi: np.ndarray
    zeta1: np.ndarray
    zeta2: np.ndarray
    a_d: np.ndarray
    t: object = None
    xi_rate: object = None
    tau_prev: object = None
    m_prev: object = None

    def copy(self) -> "ControllerState":
        arrays = (np.array(getattr(self, f), dtype=float) for f in ("W_hat", "xi", "zeta1", "zeta2", "a_d"))
        extra = {f: (None if getattr(self, f) is None else np.array(getattr(self, f), dtype=float))
                 for f in ("xi_rate", "tau_prev", "m_prev")}
        return ControllerState(*arrays, t=self.t, **extra)


def make_config(*, law: str = "npftcsc", preset: str = "paper", gains: dict | None = None,
                model: ArmModel, rbf: RBFLayout, signals, dt: float,
                options: dict | None = None) -> LawConfig:
    """The law's configuration: preset values, then ``gains``/``options`` override.

    For ``law="npcsc"`` the gains ``k1, k3, k5, k7`` are set to zero
    (control_law.md section 6) whatever the preset or the overrides say; the
    returned config shows the gains in effect. Errors (``ValueError``) name
    the bad key and value.
    """
    base = _preset(preset)
    merged = dict(base["gains"])
    for name, value in (gains or {}).items():
        if name not in GAIN_NAMES:
            raise ValueError(f"gains.{name}: unknown gain (known: {', '.join(GAIN_NAMES)})")
        merged[name] = value
    if law == "npcsc":
        merged.update({name: 0.0 for name in NPCSC_ZERO_GAINS})
    opts = dict(base["options"])
    for key, value in (options or {}).items():
        if key not in OPTIONS:
            raise ValueError(f"options.{key}: unknown option (known: {', '.join(OPTIONS)})")
        opts[key] = value
    return LawConfig(law=law, gains=merged, model=model, rbf=rbf, signals=signals, dt=dt,
                     options=opts, preset=preset)


def init_state(t, q, dq, config: LawConfig, sample=None) -> ControllerState:
    """Initial state (``paper``): ``W_hat = 0``, ``zeta = 0``, ``xi = q'(0)``, ``a_d = a(0)``.

    With the option ``d_hat0`` the observer starts at ``D_hat(0) = d_hat0``
    (``xi = q'(0) - d_hat0 / gamma``). ``a(0)`` is eq. 16 at ``t``; the batch
    shape is that of ``q``, ``dq`` and any per-run gains.
    """
    if sample is None:
        sample = config.signals.sample(t)
    q = np.asarray(q, dtype=float)
    dq = np.asarray(dq, dtype=float)
    g = config.gains
    shape = np.broadcast_shapes(q.shape[:-1], dq.shape[:-1], *(np.shape(v) for v in g.values()))
    cols = _sample_columns(sample, fast=False)
    a = []
    for i in range(_N):
        a_i = _joint_terms(config.tracking_map, q[..., i], dq[..., i], [c[i] for c in cols],
                           g["k2"], config.options["inv_je_max"], config.options["margin_floor"])[7]
        a.append(a_i)
    a_d = np.broadcast_to(np.stack(np.broadcast_arrays(*a), axis=-1), shape + (_N,)).copy()
    dq_b = np.broadcast_to(dq, shape + (_N,))
    if config.ftc:
        d0 = np.broadcast_to(np.asarray(config.options["d_hat0"], dtype=float), (_N,))
        xi = initial_xi(dq_b, _expand(g["gamma"], 1), d0)
    else:
        xi = dq_b.copy()
    zeros = np.zeros(shape + (_N,))
    return ControllerState(W_hat=np.zeros(shape + (config.rbf.size, _N)), xi=np.array(xi, dtype=float),
                           zeta1=zeros, zeta2=zeros.copy(), a_d=a_d)


def step(t, q, dq, state: ControllerState, config: LawConfig, sample=None, out=None, applied=None):
    """One control step: the torque of eq. 17 and the states one period on.

    Parameters
    ----------
    t : float
        Time of the measurement [s].
    q, dq : array_like, shape ``(..., n)``
        Measured joint positions and velocities.
    state : ControllerState
        The states at ``t`` (same leading axes).
    config : LawConfig
    sample : Sample or SampleRow, optional
        The time signals at ``t`` (``config.signals.sample(t)`` if omitted;
        the offline simulator passes rows of one vectorised evaluation).
    out : ndarray, optional
        Shape ``(len(DIAG_JOINT_FIELDS),) + batch + (n,)``: receives the
        per-joint diagnostics (the ``diag`` entries are then its rows), so a
        caller can record a trace without copying.
    applied : array_like ``(..., n)``, optional
        The torque the plant reports as applied over the interval that ended
        at ``t`` (``JointState.effort``); used by the option ``applied_torque``
        (ignored without it, or when ``None``).

    Returns
    -------
    tau : ndarray ``(..., n)``
        Torque of the law (eq. 17), not saturated: the caller saturates.
    next_state : ControllerState
        The states at ``t + dt`` (forward Euler, paper; see the options).
    diag : dict
        The :data:`DIAG_JOINT_FIELDS` (``(..., n)``), ``t``, ``w_norm`` (of the
        ``W_hat`` used in this step) and ``floored`` (True where a map margin
        was floored this step: a state on, outside or within the floor of a bound).
    """
    if sample is None:
        sample = config.signals.sample(t)
    if config._fast and _is_vector(q) and _is_vector(dq) and state.xi.ndim == 1:
        try:
            result = _step_single(t, q, dq, state, config, sample, out, applied)
        except (ArithmeticError, ValueError):
            result = None  # degenerate numbers: numpy turns them into inf/nan instead
        if result is not None:
            return result
    with np.errstate(all="ignore"):
        return _step_array(t, np.asarray(q, dtype=float), np.asarray(dq, dtype=float), state, config,
                           sample, out, applied)


class StepDiag(Mapping):
    """The ``diag`` of a single-run step: the ``(25, n)`` block's rows by name, and the scalars.

    Keys: :data:`DIAG_JOINT_FIELDS` (row ``k`` of :attr:`block`, a view),
    ``w_norm``, ``t``, ``floored``; a read-only mapping built without a dict
    of 25 views (the node reads two keys per step).
    """

    __slots__ = ("block", "w_norm", "t", "floored")

    _SCALARS = ("w_norm", "t", "floored")

    def __init__(self, block, w_norm, t, floored):
        self.block = block
        self.w_norm = w_norm
        self.t = t
        self.floored = floored

    def __getitem__(self, key):
        k = _DIAG_INDEX.get(key)
        if k is not None:
            return self.block[k]
        if key in StepDiag._SCALARS:
            return getattr(self, key)
        raise KeyError(key)

    def __iter__(self):
        yield from DIAG_JOINT_FIELDS
        yield from StepDiag._SCALARS

    def __len__(self):
        return len(DIAG_JOINT_FIELDS) + len(StepDiag._SCALARS)


# ---------------------------------------------------------------------------- internals


def _is_vector(x) -> bool:
    return type(x) is list or (isinstance(x, np.ndarray) and x.ndim == 1)


def _step_single(t, q, dq, state, config, sample, out, applied=None):
    """Eqs. 4, 6, 13-18 for one run, in plain floats (the node's hot path, ``step``'s fast path).

    The same functions as :func:`_step_array` (:func:`_elementwise` per
    joint on floats, :func:`.discrete.saturate`, :func:`.observer.sig`) with
    everything of size ``n`` kept as Python floats; numpy only for the
    network (``phi``, ``W_hat^T phi`` and eq. 18 on the ``(l, n)`` weights).
    """
    qc = q if type(q) is list else q.tolist()
    dqc = dq if type(dq) is list else dq.tolist()
    q0, q1 = qc
    w0, w1 = dqc
    if not math.isfinite(q0 + q1 + w0 + w1):       # inf - inf is nan too
        return None                                # the array path makes inf/nan of it
    g = config.gains
    dt = config.dt
    opts = config.options
    xi = state.xi.tolist()
    if opts["elapsed_dt"] and state.t is not None and state.xi_rate is not None:
        # issue 7: the observer (eq. 6) integrated over the interval that really elapsed since
        # the last measurement answered, not over the nominal period (core.discrete)
        xi = elapsed_correction(xi, state.xi_rate.tolist(), t - state.t, dt)
    use_applied = opts["applied_torque"] and config.ftc
    if use_applied and applied is not None and state.tau_prev is not None:
        # the observer (eq. 6) re-integrated with the torque the plant reports as applied
        app = applied if type(applied) is list else [float(v) for v in applied]
        xi = applied_correction(xi, app, state.tau_prev.tolist(), state.m_prev.tolist(), t - state.t, dt)
    z1c, z2c, adc = state.zeta1.tolist(), state.zeta2.tolist(), state.a_d.tolist()
    # per joint: the 14 SAMPLE_FIELDS
    rows = sample.joints if type(sample) is SampleRow else list(zip(*_sample_columns(sample, True)))
    W = state.W_hat
    phi = _features_aug(config.rbf, np.array((q0, q1, w0, w1, q0 * q0 + q1 * q1 + w0 * w0 + w1 * w1, 1.0)))
    Wphi = (phi @ W).tolist()                                              # eq. 4
    j0 = _elementwise(config, g, q0, w0, rows[0], xi[0], z1c[0], z2c[0], adc[0], Wphi[0])
    j1 = _elementwise(config, g, q1, w1, rows[1], xi[1], z1c[1], z2c[1], adc[1], Wphi[1])
    u0, u1 = j0[_U], j1[_U]

    # eq. 17: tau = M(q) u, closed-form 2 x 2 with the controller's model
    p1, p2, p3, _, _ = config.model.p
    c2 = math.cos(q1)
    m11 = p1 + p2 + 2.0 * p3 * c2
    m12 = p2 + p3 * c2
    tau_c = [m11 * u0 + m12 * u1, m12 * u0 + p2 * u1]
    xi_n = [j0[_NEXT[0]], j1[_NEXT[0]]]
    limit = opts["tau_limit"]
    if limit[0] != math.inf or limit[1] != math.inf:
        # the law's own torque limit (issue 7): the observer (eq. 6) integrates M^-1 of the clipped torque
        tau_c, u_sat, _ = saturate(tau_c, limit, m11, m12, p2)
        if config.ftc:
            xi_n = [xi_n[0] + dt * (u_sat[0] - u0), xi_n[1] + dt * (u_sat[1] - u1)]

    # eq. 18: w_hat_i' = eta (v2_i / J2_i phi - k6 w_hat_i - k7 sig(w_hat_i)^p), forward Euler,
    # on the (n, l) memory layout (W_hat is handed out as its (l, n) view, as by _step_array):
    # a row per joint runs along l, where the (l, n) layout makes numpy loop over pairs
    Wm = W.T
    if not Wm.flags.c_contiguous:
        Wm = np.ascontiguousarray(Wm)
    c_eta = dt * g["eta"]
    Wm_n = Wm * (1.0 - c_eta * g["k6"])
    Wm_n += np.multiply.outer((c_eta * j0[_RW], c_eta * j1[_RW]), phi)
    k7 = g["k7"]
    if k7 != 0.0:
        s = np.abs(Wm)                         # sig(W)^p (observer.sig), in place
        np.power(s, g["p"], out=s)
        np.copysign(s, Wm, out=s)
        s *= c_eta * k7
        Wm_n -= s
    W_n = Wm_n.T

    # the next state's (n,) vectors as the rows of one array (views, never written: one
    # conversion instead of one per vector)
    vectors = [xi_n, (j0[_NEXT[1]], j1[_NEXT[1]]), (j0[_NEXT[2]], j1[_NEXT[2]]), (j0[_NEXT[3]], j1[_NEXT[3]])]
    if opts["elapsed_dt"]:
        vectors.append(((xi_n[0] - xi[0]) / dt, (xi_n[1] - xi[1]) / dt))
    if use_applied:
        vectors.append(tau_c)
    block = np.array(vectors)
    next_state = ControllerState(W_n, block[0], block[1], block[2], block[3])
    if opts["elapsed_dt"]:
        next_state.t = t
        next_state.xi_rate = block[4]
    if use_applied:
        next_state.t = t
        next_state.tau_prev = block[-1]
        next_state.m_prev = np.array((m11, m12, p2))
    # the (25, n) diagnostics: column i = joint i's DIAG_JOINT_FIELDS
    if out is None:
        out = np.empty((len(DIAG_JOINT_FIELDS), _N))
    r0, r1 = rows
    out.T[...] = ((q0, w0) + _sample_diag(r0) + j0[:_NDIAG] + (tau_c[0],),
                  (q1, w1) + _sample_diag(r1) + j1[:_NDIAG] + (tau_c[1],))
    diag = StepDiag(out, math.sqrt(float(np.vdot(Wm, Wm))), t, j0[_FL] or j1[_FL])
    return np.array(tau_c), next_state, diag


def _step_array(t, q, dq, state, config, sample, out, applied=None):
    """Eqs. 4, 6, 13-18 on ``(..., n)`` arrays: every joint at once, per-run gains get a joint axis."""
    g = config.gains
    dt = config.dt
    k6, k7, p, eta = g["k6"], g["k7"], g["p"], g["eta"]
    W = state.W_hat
    xi = state.xi
    if config.options["elapsed_dt"] and state.t is not None and state.xi_rate is not None:
        # issue 7: the observer (eq. 6) integrated over the interval that really elapsed
        xi = elapsed_correction(xi, state.xi_rate, t - state.t, dt)
    use_applied = config.options["applied_torque"] and config.ftc
    if use_applied and applied is not None and state.tau_prev is not None:
        # the observer (eq. 6) re-integrated with the torque the plant reports as applied
        xi = applied_correction(xi, applied, state.tau_prev, np.moveaxis(state.m_prev, -1, 0), t - state.t, dt)

    phi = features(config.rbf, np.concatenate(np.broadcast_arrays(q, dq), axis=-1))   # eq. 4
    Wphi = np.matmul(phi[..., None, :], W)[..., 0, :]
    gj = {name: _expand(value, 1) for name, value in g.items()}
    cols = [np.asarray(getattr(sample, name), dtype=float) for name in SAMPLE_FIELDS]
    allj = _elementwise(config, gj, q, dq, cols, xi, state.zeta1, state.zeta2, state.a_d, Wphi)
    u = [allj[_U][..., 0], allj[_U][..., 1]]
    r_w = allj[_RW]
    floored = np.any(allj[_FL], axis=-1)
    c2 = np.cos(q[..., 1])

    # eq. 17: tau = M(q) u, closed-form 2 x 2 with the controller's model
    p1, p2, p3, _, _ = config.model.p
    m11 = p1 + p2 + 2.0 * p3 * c2
    m12 = p2 + p3 * c2
    tau_c = [m11 * u[0] + m12 * u[1], m12 * u[0] + p2 * u[1]]
    limit = config.options["tau_limit"]
    xi_fix = None
    if limit[0] != math.inf or limit[1] != math.inf:
        # the law's own torque limit (issue 7): the observer (eq. 6) integrates M^-1 of the clipped torque
        tau_c, u_sat, _ = saturate(tau_c, limit, m11, m12, p2)
        if config.ftc:
            xi_fix = [dt * (u_sat[0] - u[0]), dt * (u_sat[1] - u[1])]

    # eq. 18 on the (..., n, l) memory layout (W_hat is handed out as its (..., l, n) view):
    # the outer product phi v2/J2 then runs along l, and two buffers serve every pass
    Wm = np.swapaxes(W, -1, -2)
    c_eta = dt * _expand(eta, 2)
    Wm_n = np.multiply(Wm, 1.0 - c_eta * _expand(k6, 2), order="C")
    tmp = np.multiply(phi[..., None, :], (r_w * (dt * _expand(eta, 1)))[..., :, None])
    Wm_n += tmp
    if np.any(np.asarray(k7) != 0.0):
        # (dt eta k7) sig(W)^p = copysign(exp(p ln|W| + ln(dt eta k7)), W); ln 0 = -inf gives 0
        np.abs(Wm, out=tmp)
        np.log(tmp, out=tmp)
        tmp *= _expand(p, 2)
        tmp += np.log(c_eta * _expand(k7, 2))
        np.exp(tmp, out=tmp)
        np.copysign(tmp, Wm, out=tmp)
        Wm_n -= tmp
    W_n = np.swapaxes(Wm_n, -1, -2)

    tau = np.stack(np.broadcast_arrays(*tau_c), axis=-1)
    shape = tau.shape
    next_state = ControllerState(W_n, *(_full(allj[k], shape) for k in _NEXT))
    if xi_fix is not None:
        next_state.xi = next_state.xi + np.stack(np.broadcast_arrays(*xi_fix), axis=-1)
    values = [q, dq] + [cols[k] for k in _SAMPLE_DIAG] + list(allj[:_NDIAG]) + [tau]
    diag = {}
    for j, (name, value) in enumerate(zip(DIAG_JOINT_FIELDS, values)):
        if out is not None:
            out[j] = value
            value = out[j]
        diag[name] = value
    diag["w_norm"] = np.sqrt(np.einsum("...ln,...ln->...", W, W))
    if config.options["elapsed_dt"]:
        next_state.t = t
        next_state.xi_rate = (next_state.xi - np.asarray(xi, dtype=float)) / dt
    if use_applied:
        next_state.t = t
        next_state.tau_prev = tau
        next_state.m_prev = np.stack(np.broadcast_arrays(m11, m12, np.broadcast_to(p2, np.shape(m11))), axis=-1)
    diag["t"] = t
    diag["floored"] = floored
    return tau, next_state, diag


#: Positions in the tuple of :func:`_elementwise`.
_NDIAG = 14                      # eps1 ... Wphi: the diagnostics, in DIAG_JOINT_FIELDS order
_U, _NEXT, _RW, _FL = 14, (15, 16, 17, 18), 19, 20   # u; next xi, zeta1, zeta2, a_d; v2/J2; floored


_ELEMENTWISE_GAINS = itemgetter("k1", "k2", "k3", "k4", "k5", "omega", "gamma", "p")


def _elementwise(config, g, q, dq, s, xi, z1, z2, a_d, Wphi):
    """Everything of the law that is element-wise per joint (floats or ``(..., n)`` arrays).

    Returns ``(eps1, eps2, eps_r, e1, eps_e, e2, v1, v2, zeta1, zeta2, a, a_d,
    D_hat, Wphi, u, xi_next, zeta1_next, zeta2_next, a_d_next, v2/J2, floored)``
    where ``tau = M u`` (eq. 17).
    """
    opts = config.options
    dt = config.dt
    ftc = config.ftc
    k1, k2, k3, k4, k5, omega, gamma, p = _ELEMENTWISE_GAINS(g)
    eps1, eps_r, e1, eps_e, eps2, J2, P2t, a, floored, J1, inv_je = _joint_terms(
        config.tracking_map, q, dq, s, k2, opts["inv_je_max"], opts["margin_floor"])
    if opts["omega_rate"] > 0.0:                    # eq. 15, time constant stretched to the rate (issue 7)
        omega = filter_time_constant(omega, J1, J2, inv_je, dt, opts["omega_rate"])
    if opts["filter"] == "exact":                   # eq. 15, exact step for a held a
        decay = math.exp(-dt / omega) if type(omega) is float else np.exp(-dt / omega)
        a_d_n = a + (a_d - a) * decay
        a_d_dot = (a_d_n - a_d) / dt
    else:                                           # eq. 15, forward Euler (paper)
        a_d_dot = (a - a_d) / omega
        a_d_n = a_d + dt * a_d_dot
    e2 = eps2 - a_d                                 # eq. 10
    v1 = eps_e - z1                                 # eq. 11
    v2 = e2 - z2                                    # eq. 12
    D_hat = estimate(dq, xi, gamma) if ftc else 0.0 * eps2            # eq. 6 (NPCSC: 0)
    u = -Wphi - D_hat + P2t + J2 * (a_d_dot - v1 - k4 * e2)          # eq. 17: tau = M u
    z1_n = z1 + dt * (-k2 * z1 + z2 + (a_d - a) + k3 * sig(v1, p))   # eq. 13
    z2_n = z2 + dt * (-k4 * z2 + k5 * sig(v2, p))                    # eq. 14
    # eq. 6 observer; M^-1 tau = u exactly (the controller's own M)
    xi_n = xi + dt * xi_rate(Wphi, u, D_hat, k1, gamma, p) if ftc else xi
    return (eps1, eps2, eps_r, e1, eps_e, e2, v1, v2, z1, z2, a, a_d, D_hat, Wphi,
            u, xi_n, z1_n, z2_n, a_d_n, v2 / J2, floored)


def _joint_terms(tracking_map, q, dq, s, k2, inv_je_max, floor):
    """Eqs. 7-9 and 16 for one joint: the mapped states and the virtual control ``a``.

    ``tracking_map`` False: ``eps_e = e1`` (``Je = 1``, ``Phie_t = 0``).
    ``s`` is the joint's column of the sample in :data:`SAMPLE_FIELDS` order.
    Returns ``(eps1, eps_r, e1, eps_e, eps2, J2, Phi2_t, a, floored, J1, inv_je)``
    (``inv_je``: the ``1/Je`` used in ``eps_e'``, after any cap; 1 without the map).
    """
    yd, yd_dot, pl, ph, pdl, pdh, vl, vh, vdl, vdh, tl, th, tdl, tdh = s
    eps1, J1, P1t, f1 = _invert(q, pl, ph, pdl, pdh, floor)        # eq. 7, position map
    eps_r, J1r, P1tr, fr = _invert(yd, pl, ph, pdl, pdh, floor)    # reference, same map
    eps2, J2, P2t, f2 = _invert(dq, vl, vh, vdl, vdh, floor)       # eq. 7, velocity map
    eps1_dot = (dq - P1t) / J1                                     # eq. 8
    eps_r_dot = (yd_dot - P1tr) / J1r
    e1 = eps1 - eps_r                                              # eq. 9
    floored = f1 | fr | f2
    if tracking_map:                                               # tracking map (Remark 10)
        eps_e, Je, Pet, fe = _invert(e1, tl, th, tdl, tdh, floor)
        inv_je = 1.0 / Je
        if inv_je_max != math.inf:
            inv_je = min(inv_je, inv_je_max) if type(inv_je) is float else np.minimum(inv_je, inv_je_max)
        eps_e_dot = (eps1_dot - eps_r_dot - Pet) * inv_je
        floored = floored | fe
    else:                                                          # NPCSC: eps_e = e1, Je = 1, Phie_t = 0
        eps_e = e1
        eps_e_dot = eps1_dot - eps_r_dot
        inv_je = 1.0
    a = -k2 * eps_e - eps_e_dot + eps2                             # eq. 16
    return eps1, eps_r, e1, eps_e, eps2, J2, P2t, a, floored, J1, inv_je


def _columns(x, fast):
    """Per-joint values: floats (fast path) or ``x[..., i]`` arrays."""
    if fast:
        if type(x) is list:
            return x
        return x.tolist() if hasattr(x, "tolist") else [float(v) for v in x]
    x = np.asarray(x, dtype=float)
    return [x[..., i] for i in range(x.shape[-1])]


def _sample_columns(sample, fast):
    if fast and type(sample) is SampleRow:
        return sample.columns
    return [_columns(getattr(sample, name), fast) for name in SAMPLE_FIELDS]


def _full(x, shape):
    """``x`` as an array of ``shape`` (fresh results pass through; broadcast ones are copied)."""
    return x if x.shape == shape else np.broadcast_to(x, shape).copy()


def _expand(g, k):
    """A per-run gain with ``k`` trailing unit axes (floats pass through)."""
    if type(g) is float:
        return g
    g = np.asarray(g, dtype=float)
    return g.reshape(g.shape + (1,) * k)
