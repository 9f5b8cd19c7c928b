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

One path, one function per equation (:func:`mapped_states` eqs. 7-9,
:func:`virtual_control` eq. 16, :func:`command_filter` and
:func:`filter_omega` eq. 15, :func:`compensators_next` eqs. 13-14,
:func:`torque` eq. 17 through the model's ``M(q)``,
:func:`observer_at_measurement` and :func:`observer_next` eq. 6 with its
discrete corrections, :func:`weights_next` eq. 18), on ``(..., n)`` arrays:
a leading batch axis runs many scenarios at once (``q``, ``dq`` of shape
``(..., n)``, the state with the same leading axes, gains either floats or
arrays of the batch shape: per-run gains). A single run with float gains
(the node's 1 kHz path; numpy on ``(2,)`` arrays costs about ten times as
much per operation) carries every ``(n,)`` vector as a list of floats: the
element-wise part (:func:`joint_law`: eqs. 6-17 per joint) is evaluated
joint by joint, the rest (observer corrections, eq. 17's ``M(q) u`` and
clip through ``arm_scenario.model``, the Euler steps) by the same functions
on lists (:func:`.per_joint.per_joint`); numpy only for the network (eqs.
4, 18) and the arrays handed out (next state, diagnostics: one conversion
each). The results travel by name (:class:`JointTerms`).

References
----------
[1] Lou, Wen, Shavetov, Mathematics 13(15) 2336, 2025, eqs. 6-18.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from operator import itemgetter
from typing import NamedTuple

import numpy as np

from arm_scenario.model import ArmModel, mass_matrix, mass_times
from arm_scenario.signals import SAMPLE_FIELDS, SampleRow

from .discrete import applied_correction, elapsed_correction, filter_time_constant, saturate
from .gain_specs import checked_gains, checked_options
from .mapping import _invert
from .observer import estimate, initial_xi, sig, xi_rate
from .per_joint import per_joint
from .presets import GAIN_NAMES, OPTION_DEFAULTS, OPTIONS, preset as _preset
from .rbf import RBFLayout, features

__all__ = ["LAWS", "SAMPLE_FIELDS", "DIAG_JOINT_FIELDS", "LawConfig", "ControllerState", "SampleRow", "StepDiag",
           "JointTerms", "TERM_DIAG_FIELDS", "MappedStates", "make_config", "init_state", "step", "sig", "mapped_states",
           "virtual_control", "command_filter", "filter_omega", "compensators_next", "joint_law", "joint_terms",
           "network_output", "torque", "observer_at_measurement", "observer_next", "weights_next"]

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



@dataclass(frozen=True)
class LawConfig:
    """Everything the step needs besides the state (build it with :func:`make_config`).

    ``gains``: ``{name: float or ndarray}`` for every name of
    :data:`.presets.GAIN_NAMES` (arrays: one value per run of a batch);
    ``options``: ``{key: value}`` for every key of :data:`.presets.OPTIONS`;
    ``signals``: the scenario's ``TimeSignals`` (``sample(t) -> Sample``);
    ``dt``: control period [s]; ``model``: the controller's model, any
    :class:`arm_scenario.dynamics.DynamicsModel` of ``n`` joints (only ``M``
    is used, Assumption 3; the two-link :class:`ArmModel` by its closed form).
    """

    law: str
    gains: dict
    model: object  # DynamicsModel (ArmModel: the two-link closed form)
    rbf: RBFLayout
    signals: object
    dt: float
    options: dict = field(default_factory=lambda: dict(OPTION_DEFAULTS))
    preset: str = "paper"
    _fast: bool = field(init=False, repr=False, compare=False)
    _two_link: bool = field(init=False, repr=False, compare=False)
    _joint_options: tuple = field(init=False, repr=False, compare=False)

    def __post_init__(self):
        if self.law not in LAWS:
            raise ValueError(f"law: must be one of {', '.join(LAWS)}, got {self.law!r}")
        dt = self.dt
        if not isinstance(dt, (int, float)) or isinstance(dt, bool) or not (math.isfinite(dt) and dt > 0):
            raise ValueError(f"dt: the control period must be a positive finite number, got {dt!r}")
        object.__setattr__(self, "dt", float(dt))
        object.__setattr__(self, "gains", checked_gains(self.gains))
        n = getattr(self.model, "n", None)
        if not (isinstance(n, int) and n >= 1 and callable(getattr(self.model, "mass_matrix", None))):
            raise ValueError(f"model: need an arm model with n joints and mass_matrix(q), got {self.model!r}")
        object.__setattr__(self, "options", checked_options(self.options, n))
        if not isinstance(self.rbf, RBFLayout) or self.rbf.dim != 2 * n:
            raise ValueError(f"rbf: need an RBFLayout with centres of dimension {2 * n} (Z = [q, dq], n = {n})")
        object.__setattr__(self, "_two_link", type(self.model) is ArmModel)
        object.__setattr__(self, "_fast", all(type(v) is float for v in self.gains.values()))
        opts = self.options                         # what joint_law reads, once per joint and step
        object.__setattr__(self, "_joint_options", (self.ftc, self.tracking_map, opts["inv_je_max"],
                                                    opts["margin_floor"], opts["omega_rate"], opts["filter"]))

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
    ``(..., n)`` and ``m_prev`` ``(..., n, n)``: the torque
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
                model, rbf: RBFLayout, signals, dt: float,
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
    n = q.shape[-1]
    g = config.gains
    shape = np.broadcast_shapes(q.shape[:-1], dq.shape[:-1], *(np.shape(v) for v in g.values()))
    opts = config.options
    m = mapped_states(q, dq, _sample_columns(sample), config.tracking_map, opts["inv_je_max"],
                      opts["margin_floor"])
    a = virtual_control(_expand(g["k2"], 1), m)
    a_d = np.broadcast_to(a, shape + (n,)).copy()
    dq_b = np.broadcast_to(dq, shape + (n,))
    if config.ftc:
        d0 = np.broadcast_to(np.asarray(opts["d_hat0"], dtype=float), (n,))
        xi = initial_xi(dq_b, _expand(g["gamma"], 1), d0)
    else:
        xi = dq_b.copy()
    zeros = np.zeros(shape + (n,))
    return ControllerState(W_hat=np.zeros(shape + (config.rbf.size, n)), xi=np.array(xi, dtype=float),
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
    diag : StepDiag
        The :data:`DIAG_JOINT_FIELDS` (``(..., n)``), ``t``, ``w_norm`` (of the
        ``W_hat`` used in this step) and ``floored`` (True where a map margin
        was floored this step: a state on, outside or within the floor of a bound).
    """
    if sample is None:
        sample = config.signals.sample(t)
    if config._fast and state.xi.ndim == 1:
        try:
            qc = q if type(q) is list else np.asarray(q, dtype=float).tolist()
            dqc = dq if type(dq) is list else np.asarray(dq, dtype=float).tolist()
            n = state.xi.shape[0]
            if len(qc) == n and len(dqc) == n and math.isfinite(sum(qc) + sum(dqc)):   # inf - inf is nan too
                return _step(t, qc, dqc, state, config, sample, out, applied)
        except (ArithmeticError, ValueError, TypeError):
            pass    # degenerate numbers (or not one run's floats): numpy turns them into inf/nan instead
    with np.errstate(all="ignore"):                 # a blow-up is reported as inf/nan, not warned
        return _step(t, np.asarray(q, dtype=float), np.asarray(dq, dtype=float), state, config, sample, out,
                     applied)


def _step(t, q, dq, state, config, sample, out, applied):
    """:func:`step`'s body, the equations in order, on one representation of the per-joint vectors.

    ``q``, ``dq`` lists of floats: one run (every ``(n,)`` vector a list of
    floats, numpy for the network and the arrays of the next state only);
    arrays: ``(..., n)`` (a batch, per-run gains, non-finite numbers). The
    same functions either way (:func:`.per_joint.per_joint`).
    """
    g = config.gains
    opts = config.options
    dt = config.dt
    run = type(q) is list
    xi = observer_at_measurement(t, state, applied, config, state.xi.tolist() if run else state.xi)  # eq. 6
    phi = features(config.rbf, q + dq if run else np.concatenate((q, dq), axis=-1))   # eq. 4
    Wphi = network_output(phi, state.W_hat)                                   # eq. 4
    if run:
        Wphi = Wphi.tolist()
        z1, z2, a_d = state.zeta1.tolist(), state.zeta2.tolist(), state.a_d.tolist()
    else:
        z1, z2, a_d = state.zeta1, state.zeta2, state.a_d
    terms = joint_terms(config, q, dq, sample, xi, z1, z2, a_d, Wphi)        # eqs. 7-16, 13-14
    if config._two_link:                                                       # Assumption 3
        M = M_array = mass_matrix(config.model, q)
    else:                                   # a model's M(q) (a URDF arm); one run: its rows as floats
        M = M_array = config.model.mass_matrix(np.array(q) if run else q)
        M = M.tolist() if run else M
    tau, minv_tau = torque(M, terms.u, opts["tau_limit"])                     # eq. 17
    xi_n = observer_next(xi, terms, minv_tau, dt, config.ftc)                  # eq. 6, one period on
    W_n = weights_next(state.W_hat, phi, terms.rate_w, g, dt)                  # eq. 18

    vectors = [xi_n, terms.zeta1_next, terms.zeta2_next, terms.a_d_next]
    if opts["elapsed_dt"]:
        vectors.append(per_joint(lambda a, b: (a - b) / dt, xi_n, xi))
    applied_torque = opts["applied_torque"] and config.ftc
    if run:                         # the next state's (n,) vectors: rows of one array (views, never written)
        if applied_torque:
            vectors.append(tau)
        vectors = np.array(vectors)
        M = np.array(M_array) if applied_torque else None     # a copy of the model's array, or of the rows
    next_state = ControllerState(W_n, *vectors[:4])
    if opts["elapsed_dt"]:
        next_state.t = t
        next_state.xi_rate = vectors[4]
    block = _diag_block(out, q, dq, sample, terms.diag, tau)
    if run:
        tau = np.array(tau)
    if applied_torque:
        next_state.t = t
        next_state.tau_prev = vectors[-1] if run else tau
        next_state.m_prev = M
    return tau, next_state, StepDiag(block, _norm(state.W_hat), t, terms.floored)


class StepDiag(Mapping):
    """The ``diag`` of a step: the ``(25, ..., n)`` block's rows by name, and the scalars.

    Keys: :data:`DIAG_JOINT_FIELDS` (row ``k`` of :attr:`block`, a view),
    ``w_norm``, ``t``, ``floored``; a read-only mapping built without a dict
    of 25 views (the node reads two keys per step). ``w_norm`` and
    ``floored`` are a float and a bool for one run, arrays of the batch
    shape for a batch.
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


# ---------------------------------------------------------------------------- the equations


class MappedStates(NamedTuple):
    """Eqs. 7-9 (and the tracking map of Remark 10) at one instant: floats or ``(..., n)`` arrays."""

    eps1: object        #: ``Phi1^-1(q)``, position map (eq. 7)
    eps_r: object       #: ``Phi1^-1(y_d)``, the reference through the same map
    e1: object          #: ``eps1 - eps_r`` (eq. 9)
    eps_e: object       #: ``Phie^-1(e1)`` (``e1`` without the tracking map)
    eps_e_dot: object   #: ``(eps1' - eps_r' - Phie_t) / Je`` (eq. 8; ``1/Je`` capped)
    eps2: object        #: ``Phi2^-1(q')``, velocity map (eq. 7)
    J1: object          #: ``dPhi1/deps`` at ``eps1``
    J2: object          #: ``dPhi2/deps`` at ``eps2``
    Phi2_t: object      #: ``dPhi2/dt`` at ``eps2``
    inv_je: object      #: the ``1/Je`` used (1 without the tracking map)
    floored: object     #: True where a map margin was floored


def mapped_states(q, dq, s, tracking_map, inv_je_max, floor) -> MappedStates:
    """Eqs. 7-9: the measured and reference states through the maps of Section 3.

    ``s``: the 14 :data:`SAMPLE_FIELDS` values (one joint's floats, or
    ``(..., n)`` arrays). ``tracking_map`` False (NPCSC, or the option off):
    ``eps_e = e1`` (``Je = 1``, ``Phie_t = 0``).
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
    else:                                                          # eps_e = e1, Je = 1, Phie_t = 0
        eps_e = e1
        eps_e_dot = eps1_dot - eps_r_dot
        inv_je = 1.0
    return MappedStates(eps1, eps_r, e1, eps_e, eps_e_dot, eps2, J1, J2, P2t, inv_je, floored)


def virtual_control(k2, m: MappedStates):
    """Eq. 16: ``a = -k2 eps_e - eps_e' + eps2``."""
    return -k2 * m.eps_e - m.eps_e_dot + m.eps2


def command_filter(a, a_d, omega, dt, kind):
    """Eq. 15, ``omega a_d' = a - a_d``, over one period with ``a`` held.

    ``kind`` ``"euler"`` (paper): ``a_d' = (a - a_d) / omega``, ``a_d += dt a_d'``;
    ``"exact"``: ``a_d += (a - a_d)(1 - e^(-dt/omega))`` and ``a_d'`` that
    increment over ``dt``. Returns ``(a_d', a_d next)``; ``a_d'`` enters eq. 17.

    >>> command_filter(1.0, 0.0, 0.01, 1e-3, "euler")
    (100.0, 0.1)
    >>> [round(v, 6) for v in command_filter(1.0, 0.0, 0.01, 1e-3, "exact")]
    [95.162582, 0.095163]
    """
    if kind == "exact":
        decay = math.exp(-dt / omega) if type(omega) is float else np.exp(-dt / omega)
        a_d_n = a + (a_d - a) * decay
        return (a_d_n - a_d) / dt, a_d_n
    a_d_dot = (a - a_d) / omega
    return a_d_dot, a_d + dt * a_d_dot


def filter_omega(omega, m: MappedStates, dt, kappa):
    """Eq. 15's time constant, stretched to the rate of its fast mode when ``kappa > 0`` (:mod:`.discrete`)."""
    if kappa > 0.0:
        return filter_time_constant(omega, m.J1, m.J2, m.inv_je, dt, kappa)
    return omega


def compensators_next(z1, z2, a, a_d, v1, v2, k2, k3, k4, k5, p, dt):
    """Eqs. 13-14 by forward Euler: ``(zeta1, zeta2)`` one period on.

    ``zeta1' = -k2 zeta1 + zeta2 + (a_d - a) + k3 sig(v1)^p``,
    ``zeta2' = -k4 zeta2 + k5 sig(v2)^p``.
    """
    z1_n = z1 + dt * (-k2 * z1 + z2 + (a_d - a) + k3 * sig(v1, p))
    z2_n = z2 + dt * (-k4 * z2 + k5 * sig(v2, p))
    return z1_n, z2_n


class JointTerms(NamedTuple):
    """Everything of a step that is element-wise per joint, by name.

    ``diag``: the law's diagnostics ``eps1 ... Wphi`` (rows 10-23 of
    :data:`DIAG_JOINT_FIELDS`, also by name: ``terms.e1``), ``(14, ..., n)``
    for a batch, and for one run per joint: ``n`` tuples, each of
    :func:`joint_law`'s values, the 14 first (``terms.e1`` is then a list);
    ``u`` the bracket of eq. 17 (``tau = M u``); ``xi_dot`` the rate of eq.
    6 with ``M^-1 tau = u``; ``zeta1_next``, ``zeta2_next``, ``a_d_next``
    eqs. 13-15 one period on; ``rate_w`` the ``v2 / J2`` of eq. 18:
    ``(..., n)`` arrays for a batch, tuples of ``n`` floats for one run. ``floored``: True where a map margin
    was floored (a bool for one run, the batch shape for a batch: any joint).
    """

    diag: np.ndarray
    u: object
    xi_dot: object
    zeta1_next: object
    zeta2_next: object
    a_d_next: object
    rate_w: object
    floored: object

    def __getattr__(self, name):
        try:
            k = _TERM_INDEX[name]
        except KeyError:
            raise AttributeError(name) from None
        if type(self.diag) is list:                 # one run: per-joint tuples
            return [joint[k] for joint in self.diag]
        return self.diag[k]


#: The diagnostics of :class:`JointTerms` (``diag`` rows), in :data:`DIAG_JOINT_FIELDS` order.
TERM_DIAG_FIELDS = ("eps1", "eps2", "eps_r", "e1", "eps_e", "e2", "v1", "v2", "zeta1", "zeta2", "a", "a_d",
                    "D_hat", "Wphi")
_TERM_INDEX = {name: k for k, name in enumerate(TERM_DIAG_FIELDS)}


_N_DIAG_TERMS = len(TERM_DIAG_FIELDS)  # values of joint_law that are diagnostics (eps1 ... Wphi)


#: The gains :func:`joint_law` uses, in the order it unpacks them.
_JOINT_GAINS = itemgetter("k1", "k2", "k3", "k4", "k5", "omega", "gamma", "p")


def joint_law(config, gains, q, dq, s, xi, z1, z2, a_d, Wphi) -> tuple:
    """Eqs. 6-17 element-wise: one joint's floats, or ``(..., n)`` arrays of every joint.

    ``gains``: ``k1, k2, k3, k4, k5, omega, gamma, p`` (``_JOINT_GAINS`` of
    the gains, taken once per step). Returns the 14 :data:`TERM_DIAG_FIELDS`,
    then ``u, xi_dot, zeta1_next, zeta2_next, a_d_next, rate_w, floored``
    (one plain tuple: one joint of one run is evaluated in Python floats,
    see :func:`joint_terms`).
    """
    ftc, tracking_map, inv_je_max, floor, kappa, kind = config._joint_options
    k1, k2, k3, k4, k5, omega, gamma, p = gains
    dt = config.dt
    m = mapped_states(q, dq, s, tracking_map, inv_je_max, floor)          # eqs. 7-9
    a = virtual_control(k2, m)                                             # eq. 16
    omega = filter_omega(omega, m, dt, kappa)                              # eq. 15, stretched
    a_d_dot, a_d_n = command_filter(a, a_d, omega, dt, kind)               # eq. 15
    e2 = m.eps2 - a_d                                                       # eq. 10
    v1 = m.eps_e - z1                                                       # eq. 11
    v2 = e2 - z2                                                            # eq. 12
    if ftc:
        D_hat = estimate(dq, xi, gamma)                                     # eq. 6
    else:
        D_hat = 0.0 * m.eps2                                                # NPCSC: no observer
    u = -Wphi - D_hat + m.Phi2_t + m.J2 * (a_d_dot - v1 - k4 * e2)          # eq. 17: tau = M u
    xi_dot = xi_rate(Wphi, u, D_hat, k1, gamma, p) if ftc else D_hat       # eq. 6
    z1_n, z2_n = compensators_next(z1, z2, a, a_d, v1, v2, k2, k3, k4, k5, p, dt)
    return (m.eps1, m.eps2, m.eps_r, m.e1, m.eps_e, e2, v1, v2, z1, z2, a, a_d, D_hat, Wphi,
            u, xi_dot, z1_n, z2_n, a_d_n, v2 / m.J2, m.floored)


def joint_terms(config, q, dq, sample, xi, z1, z2, a_d, Wphi) -> JointTerms:
    """:func:`joint_law` for every joint: the :class:`JointTerms`.

    ``q`` a list of floats (one run with float gains, the node's 1 kHz
    path; every vector a list of floats): each joint is evaluated in
    Python floats (about ten times cheaper than numpy on ``(n,)`` arrays)
    and the terms are per-joint lists (``diag``: 14 sequences of ``n``
    floats); arrays (a batch, per-run gains, a non-finite state): one
    evaluation on the arrays, ``(..., n)`` arrays. The same function on the
    same numbers.
    """
    if type(q) is list:
        rows = sample.joints if type(sample) is SampleRow else list(zip(*_sample_columns(sample, True)))
        g = _JOINT_GAINS(config.gains)
        joints = [joint_law(config, g, q_i, dq_i, s_i, xi_i, z1_i, z2_i, a_d_i, Wphi_i)
                  for q_i, dq_i, s_i, xi_i, z1_i, z2_i, a_d_i, Wphi_i in zip(q, dq, rows, xi, z1, z2, a_d, Wphi)]
        u, xi_dot, z1_n, z2_n, a_d_n, rate_w, floored = list(zip(*joints))[_N_DIAG_TERMS:]
        return JointTerms(joints, u, xi_dot, z1_n, z2_n, a_d_n, rate_w, any(floored))
    g = {name: _expand(value, 1) for name, value in config.gains.items()}
    with np.errstate(all="ignore"):                 # a blow-up is reported as inf/nan, not warned
        values = joint_law(config, _JOINT_GAINS(g), q, dq, _sample_columns(sample), xi, z1, z2, a_d, Wphi)
    shapes = {np.shape(v) for v in values}
    shape = shapes.pop() if len(shapes) == 1 else np.broadcast_shapes(*shapes)
    full = [v if np.shape(v) == shape else np.broadcast_to(v, shape) for v in values[:-1]]
    return JointTerms(np.stack(full[:_N_DIAG_TERMS]), *full[_N_DIAG_TERMS:], np.any(values[-1], axis=-1))


def network_output(phi, W_hat):
    """Eq. 4: ``W_hat^T phi``, ``(..., n)`` from ``phi`` ``(..., l)`` and ``W_hat`` ``(..., l, n)``."""
    if phi.ndim == 1:
        return phi @ W_hat
    return np.matmul(phi[..., None, :], W_hat)[..., 0, :]


def torque(M, u, limit):
    """Eq. 17: ``tau = M(q) u``, then the law's own torque limit (option ``tau_limit``).

    Returns ``(tau, minv_tau)``: ``minv_tau`` is ``M^-1`` of the clipped
    torque, what the observer of eq. 6 integrates, or None without a limit.
    One run: ``M`` a list of rows, ``u`` and the results lists of floats
    (``arm_scenario.model.mass_times`` in float arithmetic); a batch: arrays.
    """
    tau = mass_times(M, u)
    if limit.count(math.inf) == len(limit):
        return tau, None
    tau, minv_tau, _ = saturate(tau, limit, M)
    return tau, minv_tau


def observer_at_measurement(t, state, applied, config, xi=None):
    """Eq. 6's state ``xi`` at the measurement ``t``, with the discrete corrections of the interval that ended.

    ``elapsed_dt``: integrated over the time that really elapsed since the
    last answered measurement (:func:`.discrete.elapsed_correction`);
    ``applied_torque``: re-integrated with the torque the plant reports as
    applied (:func:`.discrete.applied_correction`). The paper: ``state.xi``.
    ``xi``: ``state.xi`` as the step carries it (a list of floats for one
    run: the result is one too; default ``state.xi``).
    """
    opts = config.options
    if xi is None:
        xi = state.xi
    if state.t is None:
        return xi
    run = type(xi) is list
    if opts["elapsed_dt"] and state.xi_rate is not None:
        xi = elapsed_correction(xi, state.xi_rate.tolist() if run else state.xi_rate, t - state.t, config.dt)
    if opts["applied_torque"] and config.ftc and applied is not None and state.tau_prev is not None:
        if run:
            applied = applied if type(applied) is list else np.asarray(applied, dtype=float).tolist()
            tau_prev = state.tau_prev.tolist()
            if applied == tau_prev:
                return xi                   # the command acted as sent (the node's usual step): + 0
            xi = applied_correction(xi, applied, tau_prev, state.m_prev.tolist(), t - state.t, config.dt)
        else:
            xi = applied_correction(xi, applied, state.tau_prev, state.m_prev, t - state.t, config.dt)
    return xi


def observer_next(xi, terms: JointTerms, minv_tau, dt, ftc):
    """Eq. 6 one period on by forward Euler, ``xi + dt xi'``, with the law's torque limit.

    ``xi'`` takes ``M^-1 tau = u`` (eq. 17 with the controller's own ``M``);
    when the law clipped ``tau``, ``dt (M^-1 tau_clipped - u)`` is added:
    the observer integrates the torque that is sent (no windup). NPCSC has
    no observer (``xi`` unchanged). Lists of floats (one run) or arrays.
    """
    if not ftc:
        return xi
    if minv_tau is None:
        return per_joint(lambda x, rate: x + dt * rate, xi, terms.xi_dot)
    return per_joint(lambda x, rate, minv, u: x + dt * rate + dt * (minv - u), xi, terms.xi_dot, minv_tau, terms.u)


def weights_next(W_hat, phi, rate_w, g, dt):
    """Eq. 18 by forward Euler: ``w_hat_i += dt eta (v2_i / J2_i phi - k6 w_hat_i - k7 sig(w_hat_i)^p)``.

    Computed on the ``(..., n, l)`` memory layout (``W_hat`` is handed out
    as its ``(..., l, n)`` view): a row per joint runs along ``l``.
    ``rate_w`` (``v2 / J2``): a list of floats (one run) or ``(..., n)``.
    """
    eta, k6, k7 = g["eta"], g["k6"], g["k7"]
    Wm = W_hat.swapaxes(-1, -2)
    c_eta = dt * eta
    decay = 1.0 - _expand(c_eta * k6, 2)
    Wm_n = Wm * decay if Wm.flags.c_contiguous else np.multiply(Wm, decay, order="C")   # (..., n, l) rows
    rate = np.multiply(_expand(c_eta, 1), rate_w)                            # dt eta v2_i / J2_i
    if rate.ndim == 1:                                                       # one run: rows rate_i phi
        Wm_n += np.multiply.outer(rate, phi)
    else:
        Wm_n += rate[..., :, None] * phi[..., None, :]
    if (k7 != 0.0) if type(k7) is float else np.count_nonzero(k7):
        leak = sig(Wm, _expand(g["p"], 2))
        leak *= _expand(c_eta * k7, 2)
        Wm_n -= leak
    return Wm_n.swapaxes(-1, -2)


# ---------------------------------------------------------------------------- internals


def _norm(W_hat):
    """``|W_hat|`` (Frobenius) per run: a float for one run."""
    if W_hat.ndim == 2:
        Wm = W_hat.T
        return math.sqrt(float(np.vdot(Wm, Wm)))
    return np.sqrt(np.einsum("...ln,...ln->...", W_hat, W_hat))


def _diag_block(out, q, dq, sample, diag_rows, tau):
    """The ``(25, ..., n)`` diagnostics in :data:`DIAG_JOINT_FIELDS` order (into ``out`` if given).

    One run (``q`` a list, ``diag_rows`` per joint, :class:`JointTerms`): a joint's 25 floats
    are a column, the block one conversion of ``n`` tuples.
    """
    if type(q) is list:
        joints = sample.joints if type(sample) is SampleRow else list(zip(*_sample_columns(sample, True)))
        if out is None:
            out = np.empty((len(DIAG_JOINT_FIELDS), len(q)))
        out.T[...] = [(q_i, dq_i) + _sample_diag(s_i) + d_i[:_N_DIAG_TERMS] + (tau_i,)
                      for q_i, dq_i, s_i, d_i, tau_i in zip(q, dq, joints, diag_rows, tau)]
        return out
    if out is None:
        out = np.empty((len(DIAG_JOINT_FIELDS),) + tau.shape)
    out[0] = q
    out[1] = dq
    if type(sample) is SampleRow:
        out[2:10] = _sample_diag(sample.columns)
    else:
        for row, k in enumerate(_SAMPLE_DIAG, start=2):
            out[row] = getattr(sample, SAMPLE_FIELDS[k])
    out[10:10 + _N_DIAG_TERMS] = diag_rows
    out[10 + _N_DIAG_TERMS] = tau
    return out


def _sample_columns(sample, fast=False):
    """The 14 :data:`SAMPLE_FIELDS` of ``sample``: ``(..., n)`` arrays (``fast``: lists of floats)."""
    if type(sample) is SampleRow:
        return sample.columns if fast else [np.asarray(c, dtype=float) for c in sample.columns]
    if fast:
        return [np.asarray(getattr(sample, name), dtype=float).tolist() for name in SAMPLE_FIELDS]
    return [np.asarray(getattr(sample, name), dtype=float) for name in SAMPLE_FIELDS]


def _expand(g, k):
    """A per-run gain with ``k`` trailing unit axes (floats pass through)."""
    if type(g) is float:
        return g
    g = np.asarray(g, dtype=float)
    return g.reshape(g.shape + (1,) * k)
