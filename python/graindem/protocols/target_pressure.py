"""A static packing at a target pressure P*: relaxation at fixed box and a search in the volume
fraction.

A state given by its confining pressure (the V_s study of thesis ch. 6, Kim & Santamarina 2008)
must be static and at P*. The pressure servo (:mod:`graindem.protocols.servo`) drives a
*moving* packing and measures the dynamic pressure; near jamming it cannot bring an unjammed
packing back. Here every candidate ("trial") is static: one affine change of the box
(:meth:`~graindem.Simulation.deform_box_to`) to a volume fraction ν_t, then FIRE at fixed box
(:func:`graindem.protocols.fire.settle`) to max_i max(|F_i|, |T_i|/r_i)/⟨|f_c|⟩ < ``ftol``.
A relaxed trial with |P − P*|/P* ≤ ``tolerance`` ends the search.

**Path.** A search keeps a *parent*, a relaxed state on one side of its target, and makes every
trial from it. With ``path='loading'`` the parent lies below P* and the trials compress it; with
``'unloading'`` it lies above and they decompress it. A trial on the parent's side becomes the
parent if FIRE relaxed it or it is unjammed; one beyond the target, or a jammed one FIRE left
unrelaxed (a rearrangement under way), bounds the search and is undone by restoring the
parent's exact state. A given state on the wrong side (above P* for loading) is first brought
over by an *approach*: the same search in the other direction, for a relaxed state within a
factor 10 of P* on the parent's side (P*/10 … P* for loading, aiming at 0.7 P*); should it
fail (its bracket narrowing below 1e-4 in ln ν, or two parents in a row found inside a
bracket coming less than 10 % nearer in g: P jumps across the window), by jumps of
``max_strain`` against the path until a state fit to be a parent is reached. So the state
returned was reached from the given one by relaxed jumps against the path, then a monotone
sequence of relaxed jumps along it (unless the search restarted, below): a quasi-static
loading (as an oedometer test loads its sample) or unloading (the decompression branch on
which the thesis probes, §5.3.1).

The two paths differ where it matters, for a frictional packing near jamming: unloaded in small
relaxed steps, a packing of N = 256 frictional glass spheres (μ = 0.5, Hertz) keeps
P ≥ 1.9 MPa and then loses rigidity at once (P → 0 between two steps of δν = 3e-4), while
loaded from a relaxed state below it passes through every pressure from 0.2 MPa up. Unloading
cannot reach a target below such a jump; loading can. The approach matters as well: loaded
from an unjammed state, the same packing passes through barely jammed states that FIRE does not
relax within 4e4 iterations.

**Choice of ν_t.** In x = ln ν, on

    g(x) = (P(x)/P*)^{1/a} − 1,   a = 1 (linear law, eq. 3.3), 3/2 (Hertz, eq. 3.12),

which is close to linear in ν above jamming (P ∝ (ν − ν_J)^a at fixed fabric) and equal to −1
below it. Once a trial from the current parent has landed beyond P*: the secant through the two
jammed trials nearest to P* among the last two parents and that trial, kept inside the bracket
(parent, nearest trial beyond), with bisection when it leaves it or when the bracket has not
halved in two trials (Brent's safeguard). A trial beyond made from an earlier parent is not
used: on a path-dependent P(ν) it bounds nothing for the new parent. Before that: the secant
through the last two parents if both are jammed, else a Newton step with the affine bulk
modulus B_aff = (1/9) Σ_ab K_ab = dP/d ln ν of the contact network
(:func:`graindem.protocols.servo.affine_stiffness`), which bounds the relaxed one from above,
so the step falls short and stays on the parent's side; from an unjammed parent, steps of
``first_strain`` doubling each time. No jump exceeds ``max_strain`` in ln ν.

**Restarts.** Near jamming a frictional packing can pass through a range of ν in which
FIRE relaxes nothing within ``max_steps``: barely jammed clusters, contacts opening and
closing. Trials there bound the search towards its parent, which then creeps by steps of
1e-6 in ln ν, each new parent only the old one again (:data:`UNRELAXED_RUN`). After
:data:`UNRELAXED_RUN` jammed, unrelaxed trials in a row the search starts over, as often as
``max_trials`` allows: a jump of ``max_strain`` along the path from its parent (past the
range, usually beyond P*), then the approach if that lands beyond, then a new search. The
state returned was then reached by one small cycle more: for the loading path, loaded past
P* (to 1.8–2.0 P* in the case of :data:`UNRELAXED_RUN`), unloaded into the approach's window
below P*, loaded to P*. The history shows it ('restart' rows), and ``restarts`` counts the
restarts.

**Ends.** Converged when the tolerance is met. Unconverged when the bracket narrows below a
width of 1e-9 in ln ν (P jumps across P* there, or FIRE does not relax the states beyond within
``max_steps``), after ``max_trials`` trials (approach and restarts included), or when a
compression would pass ``max_volume_fraction``; the simulation is then left in the relaxed
trial nearest to P* and the result says so (``converged``, ``reason``). A state off target is
never returned as if it were at it.

**Friction.** Tangential springs carry the history. On a box jump the engine loads every
sticking spring by the tangential part of its contact's affine relative displacement,
ξ += Δl − (Δl·n′) n′ (Coulomb cap μ_s f_n at the next force evaluation), as a strain applied
over many steps would; FIRE then advances the springs by the tangential motion of the contact
points. The contacts of the current positions are recorded before every jump, and an undone
trial is undone with its springs (exact restore). P(ν) of a frictional packing depends on the
path; the search needs P to rise with ν only along it.

**Relaxation.** Every trial is relaxed by :func:`graindem.protocols.fire.settle`: FIRE with
its largest step set from the contact network (the lesser of the caps before and after the
jump) and restarted on a ladder of tolerances down to ``ftol``. Below jamming its criterion is
met only when the last overlap has gone, which takes long while P decays towards 0, so a rung
runs in parts of 5000, 10000, 20000, … iterations, and a trial still unconverged with
P < 1e-2 P* after a part is counted as unjammed, below P*, without further relaxation. This
only guides the search: such a trial is never accepted.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np
import polars as pl

from graindem.protocols.fire import network_step_cap, residual, settle
from graindem.protocols.servo import affine_stiffness
from graindem.simulation import Simulation

PATHS = ("loading", "unloading")

LAW_EXPONENT = {"linear": 1.0, "hertz": 1.5}
"""a of P ∝ (ν − ν_J)^a near jamming at fixed fabric: linear springs (eq. 3.3), Hertz (3.12)."""

BRACKET_RESOLUTION = 1e-9
"""Width in ln ν below which a bracket counts as closed."""

UNJAMMED_PRESSURE = 1e-2
"""P/P* below which a trial counts as unjammed (no secant through it)."""

APPROACH_FACTOR = 10.0
"""The approach accepts a relaxed state within this factor of P*, on the parent's side."""

APPROACH_AIM = 0.7
"""The approach aims at 0.7 P* (loading) or P*/0.7 (unloading): near the target, inside the
window."""

APPROACH_RESOLUTION = 1e-4
"""Width in ln ν below which the approach's bracket counts as closed: P jumps across the
approach's window there, and the approach gives up."""

APPROACH_STALLS = 2
"""The approach also gives up after this many parents in a row, each found inside a bracket,
that keep more than :data:`STALL_FRACTION` of the last parent's |g|: the parent creeps towards
a point where P jumps across the window."""

UNRELAXED_RUN = 3
"""The search starts over (module doc, "Restarts") after this many trials in a row that are
jammed and that FIRE did not relax. Loaded from 176 kPa towards 0.2 MPa, a frictional
glass–rubber packing (N = 256, 40 % rubber, μ = 0.5, Hertz) made 43 such trials out of 48
between ν = 0.603128 and 0.605, two of them within 1 % of P*, and found no relaxed state
nearer than 176 kPa before its 60 trials were used: one of them, continued, had not reached
the criterion 1e-9 after 4e5 FIRE iterations (criteria of 3e-6 to 4e-5, contacts opening and
closing, the largest unbalanced force on a glass sphere held by four contacts at 2e-3 of the
mean contact force). Restarting after three in a row, the search met 0.2 MPa at the second
restart, in 35 trials."""

STALL_FRACTION = 0.9
"""See :data:`APPROACH_STALLS`. A parent found by a free step (no bracket) breaks the row. Not
lower: approaching 0.14 MPa from above, frictional glass (N = 256, μ = 0.5, Hertz) found two
parents inside brackets keeping 0.32 and then 0.84 of |g| before a trial was accepted; at 0.75
the second counted as slow, and a second slow one would have abandoned an approach on its way
in for jumps of ``max_strain`` into the unjammed packing. A true creep is still caught by
:data:`APPROACH_RESOLUTION` once the bracket closes."""


@dataclass(frozen=True, eq=False)
class TargetPressureResult:
    """How :func:`reach_pressure` ended.

    Attributes:
        converged: a relaxed state with |P − P*|/P* ≤ ``tolerance`` was reached.
        target: P* [Pa].
        pressure: P of the state left in the simulation [Pa].
        error: |P − P*|/P* of that state.
        tolerance: the relative tolerance asked for.
        volume_fraction: ν of that state.
        relaxed: FIRE met ``ftol`` in that state.
        criterion: its unbalanced-force criterion max_i max(|F_i|, |T_i|/r_i)/⟨|f_c|⟩.
        ftol: the FIRE tolerance asked for.
        path: 'loading' or 'unloading'.
        trials: relaxations done (the first one, of the given state, and the approach's
            included).
        restarts: times the search started over (module doc, "Restarts").
        relaxation_steps: FIRE iterations over all trials.
        reason: why the search stopped ('tolerance met', or what went wrong).
        wall_time: seconds spent.
        history: one row per trial: trial, stage ('approach' or 'search'), kind ('start',
            'compress', 'decompress', 'restart' — the jump a restart begins with),
            volume_fraction, pressure [Pa], relaxed, fire_steps, step_cap (Δt_max/Δt),
            outcome in that stage ('accepted', 'parent', 'beyond', 'unrelaxed' — jammed, on
            the parent's side, FIRE unconverged —, 'passed' — beyond the target before any
            parent).
    """

    converged: bool
    target: float
    pressure: float
    error: float
    tolerance: float
    volume_fraction: float
    relaxed: bool
    criterion: float
    ftol: float
    path: str
    trials: int
    restarts: int
    relaxation_steps: int
    reason: str
    wall_time: float
    history: pl.DataFrame

    def as_row(self) -> dict:
        """The outcome as ``target_*`` columns of a result row."""
        return {
            "target_converged": self.converged,
            "target_reached_pressure": self.pressure,
            "target_error": self.error,
            "target_tolerance": self.tolerance,
            "target_path": self.path,
            "target_trials": self.trials,
            "target_restarts": self.restarts,
            "target_relaxation_steps": self.relaxation_steps,
            "target_reason": self.reason,
        }


# ---- the search ---------------------------------------------------------------------------


def _positive(name: str, value, *, below: float | None = None) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float) \
            or not math.isfinite(value) or value <= 0 or (below is not None and value >= below):
        bound = f" and < {below:g}" if below is not None else ""
        raise ValueError(f"{name}: = {value!r} must be a finite number > 0{bound}")
    return float(value)


def _count(name: str, value) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or value < 1:
        raise ValueError(f"{name}: = {value!r} must be an integer >= 1")
    return value


def _check_sim(sim) -> None:
    if not isinstance(sim, Simulation):
        raise ValueError(f"sim: = {sim!r} is not a graindem.Simulation")
    if sim.box is None:
        raise ValueError("sim: a target pressure needs a periodic box")
    if sim.law not in LAW_EXPONENT:
        raise ValueError(f"sim: has contact law {sim.law!r}; a target pressure needs one of "
                         f"{', '.join(LAW_EXPONENT)}")


@dataclass
class _Trial:
    """A relaxed (or, unjammed, given up) state: x = ln ν, P [Pa], its exact state."""

    x: float
    pressure: float
    relaxed: bool
    unjammed: bool
    state: dict


@dataclass(frozen=True)
class _Settings:
    ftol: float
    max_steps: int
    max_trials: int
    max_strain: float
    first_strain: float
    max_volume_fraction: float
    unjammed_pressure: float


@dataclass(frozen=True)
class _End:
    """How a search's run ended: whether it met the target, why it stopped, the trial left in
    the simulation, and whether it stopped stuck (:data:`UNRELAXED_RUN`), which a restart may
    cure."""

    converged: bool
    reason: str
    trial: _Trial
    stuck: bool = False


@dataclass
class _Log:
    rows: list[dict]
    steps: int = 0


class _Search:
    """One search for a relaxed state with P in ``window``, aiming at P_c = ``target``: the
    parent, the nearest bound, the next ln ν (module doc).

    ``d`` is the direction of the trials from the parent: +1 along ``path`` = 'loading' (the
    parent lies below P_c, trials compress) or −1 ('unloading'). A trial is on the parent's
    side when d g < 0."""

    def __init__(self, sim: Simulation, log: _Log, stage: str, target: float, path: str,
                 window: tuple[float, float], resolution: float, settings: _Settings,
                 stall_limit: int | None = None, unrelaxed_limit: int | None = None) -> None:
        self.sim, self.log, self.stage, self.cfg = sim, log, stage, settings
        self.resolution, self.stall_limit, self.stalls = resolution, stall_limit, 0
        self.unrelaxed_limit, self.unrelaxed = unrelaxed_limit, 0
        self.target, self.a = target, LAW_EXPONENT[sim.law]
        self.path, self.d = path, 1.0 if path == "loading" else -1.0
        self.window = window
        self.parents: list[_Trial] = []
        self.beyond: _Trial | None = None
        self.widths: list[float] = []
        self.best: _Trial | None = None
        self.last_step = 0.0

    # -- trials

    def g(self, t: _Trial) -> float:
        return (t.pressure / self.target) ** (1.0 / self.a) - 1.0

    def error(self, t: _Trial) -> float:
        return abs(t.pressure - self.target) / self.target

    def met(self, t: _Trial) -> bool:
        return t.relaxed and self.window[0] <= t.pressure <= self.window[1]

    def home(self, t: _Trial) -> bool:
        """On the parent's side of P_c."""
        return self.d * self.g(t) < 0

    def parent_like(self, t: _Trial) -> bool:
        """Fit to be a parent: on the parent's side, and relaxed or unjammed (a jammed trial
        that FIRE leaves unrelaxed is in the middle of a rearrangement)."""
        return self.home(t) and (t.relaxed or t.unjammed)

    def relax(self, kind: str, step_cap: float = math.inf) -> _Trial:
        """Relaxes the current state and records it as a trial of ``kind``."""
        cfg = self.cfg
        fire, cap, steps = settle(self.sim, cfg.ftol, cfg.max_steps,
                                  unjammed_pressure=cfg.unjammed_pressure, step_cap=step_cap)
        self.log.steps += steps
        p = max(self.sim.pressure(), 0.0)
        t = _Trial(x=math.log(self.sim.volume_fraction()), pressure=p, relaxed=fire.converged,
                   unjammed=p < cfg.unjammed_pressure, state=self.sim._engine.export_state())
        self.record(t, kind, steps, cap)
        return t

    def record(self, t: _Trial, kind: str, fire_steps: int, cap: float | None) -> None:
        if self.met(t):
            outcome = "accepted"
        elif self.parent_like(t):
            outcome = "parent"
        elif self.home(t):
            outcome = "unrelaxed"
        else:
            outcome = "beyond" if self.parents else "passed"
        self.log.rows.append({"trial": len(self.log.rows), "stage": self.stage, "kind": kind,
                              "volume_fraction": math.exp(t.x), "pressure": t.pressure,
                              "relaxed": t.relaxed, "fire_steps": fire_steps,
                              "step_cap": cap, "outcome": outcome})
        self.consider(t)

    def consider(self, t: _Trial) -> None:
        """Keeps ``t`` as the state to leave on a stop if it is relaxed and nearer P_c."""
        if t.relaxed and (self.best is None or self.error(t) < self.error(self.best)):
            self.best = t

    def jump_to(self, x: float) -> tuple[str, float]:
        """Affine change of the box to ln ν = x; the contacts of the current positions are
        recorded first, so their springs are loaded. Returns 'compress' or 'decompress' and
        FIRE's step cap of the contacts before the jump (a decompression opens contacts that
        the relaxation closes again)."""
        cap = network_step_cap(self.sim)
        nu = self.sim.volume_fraction()
        self.sim.deform_box_to(np.asarray(self.sim.box) * (nu / math.exp(x)) ** (1.0 / 3.0))
        return ("compress" if math.exp(x) > nu else "decompress"), cap

    def take(self, t: _Trial) -> None:
        """Files a trial of the search: as the new parent (a bound made from the old one does
        not bound the trials of the new one on a path-dependent P(ν), and is forgotten), or,
        beyond P_c or unrelaxed, as the bound if nearer the parent than the last. Counts the
        trials in a row that are jammed and unrelaxed."""
        self.unrelaxed = self.unrelaxed + 1 if not (t.relaxed or t.unjammed) else 0
        if self.parent_like(t):
            # found inside a bracket: did it get much nearer? (a free step resets the count)
            slow = self.beyond is not None and \
                abs(self.g(t)) > STALL_FRACTION * abs(self.g(self.parents[-1]))
            self.stalls = self.stalls + 1 if slow else 0
            self.last_step = t.x - self.parents[-1].x if self.parents else 0.0
            self.parents = [*self.parents[-1:], t]
            self.beyond, self.widths = None, []
        elif self.beyond is None or self.d * (t.x - self.beyond.x) < 0:
            self.beyond = t

    # -- the next trial

    def secant(self, p: _Trial, q: _Trial) -> float | None:
        """Root in x of the line through (x, g) of two trials; None unless g rises with x."""
        gp, gq = self.g(p), self.g(q)
        if q.x == p.x or (gq - gp) / (q.x - p.x) <= 0:
            return None
        return p.x - gp * (q.x - p.x) / (gq - gp)

    def newton(self, t: _Trial) -> float:
        """x of the Newton step on g with the affine bulk modulus B_aff = dP/d ln ν (≥ the
        relaxed B, so the step falls short)."""
        bulk = float(np.sum(affine_stiffness(self.sim))) / 9.0
        if bulk <= 0 or t.pressure <= 0:
            return t.x + self.d * self.cfg.first_strain
        g = self.g(t)
        return t.x - g * self.a * t.pressure / ((g + 1.0) * bulk)

    def next_x(self) -> float:
        """x of the next trial from the parent (module doc)."""
        home = self.parents[-1]
        if self.beyond is None:
            if home.unjammed:
                step = max(self.cfg.first_strain, 2.0 * abs(self.last_step))
                return home.x + self.d * min(step, self.cfg.max_strain)
            x = None
            if len(self.parents) == 2 and not self.parents[0].unjammed:
                x = self.secant(*self.parents)
            if x is None or self.d * (x - home.x) <= 0:
                x = self.newton(home)
        else:
            far = self.beyond
            width = abs(far.x - home.x)
            self.widths.append(width)
            stalled = len(self.widths) >= 3 and width > 0.5 * self.widths[-3]
            near = sorted({id(t): t for t in (*self.parents, far) if not t.unjammed}.values(),
                          key=lambda t: abs(self.g(t)))
            x = self.secant(near[0], near[1]) if len(near) >= 2 else None
            lo, hi = sorted((home.x, far.x))
            margin = 1e-3 * width
            if stalled or x is None or not lo + margin < x < hi - margin:
                x = 0.5 * (home.x + far.x)
        step = x - home.x
        return home.x + math.copysign(min(abs(step), self.cfg.max_strain), step)

    # -- the search

    def jump(self, x: float, kind: str | None = None) -> _Trial | str:
        """The trial at ln ν = x (recorded as ``kind`` if given, else as 'compress' or
        'decompress'), or why none can be made."""
        if len(self.log.rows) >= self.cfg.max_trials:
            return f"{self.cfg.max_trials} trials used"
        if math.exp(x) > self.cfg.max_volume_fraction:
            return (f"a compression to ν = {math.exp(x):.4g} would pass max_volume_fraction = "
                    f"{self.cfg.max_volume_fraction:g}")
        direction, cap = self.jump_to(x)
        return self.relax(kind or direction, cap)

    def run(self, t: _Trial) -> _End:
        """Searches from trial ``t`` (the current state); unconverged, it leaves the relaxed
        trial nearest to P_c in the simulation."""
        self.consider(t)
        out: _Trial | str = t
        # 1. against the path until on the parent's side of P_c
        while not self.met(out) and not self.parent_like(out):
            out = self.jump(out.x - self.d * self.cfg.max_strain)
            if isinstance(out, str):
                return self.stop(out, t)
            t = out
        # 2. along the path from the parent
        while not self.met(t):
            self.take(t)
            if self.parents[-1] is not t:
                self.sim._engine.import_state(self.parents[-1].state)
            if self.beyond is not None and \
                    abs(self.beyond.x - self.parents[-1].x) < self.resolution:
                cause = ("P jumps across it there" if self.beyond.relaxed else
                         "FIRE does not relax the states beyond within "
                         f"{self.cfg.max_steps} iterations")
                return self.stop(f"the bracket closed at ν = {math.exp(self.parents[-1].x):.6g}"
                                 f" without meeting P = {self.target:.4g} Pa: {cause}", t)
            if self.stall_limit is not None and self.stalls >= self.stall_limit:
                return self.stop(f"{self.stalls} parents in a row found inside a bracket came "
                                 f"less than {1 - STALL_FRACTION:.0%} nearer", t)
            if self.unrelaxed_limit is not None and self.unrelaxed >= self.unrelaxed_limit:
                return self.stop(f"{self.unrelaxed} trials in a row were jammed states FIRE "
                                 f"did not relax within {self.cfg.max_steps} iterations", t,
                                 stuck=True)
            out = self.jump(self.next_x())
            if isinstance(out, str):
                return self.stop(out, t)
            t = out
        return _End(True, "tolerance met", t)

    def stop(self, reason: str, last: _Trial, stuck: bool = False) -> _End:
        final = self.best or last
        self.sim._engine.import_state(final.state)
        return _End(False, reason, final, stuck)

    def start_over(self) -> tuple[_Search, _Trial | str]:
        """A new search for the same P_c and a first trial for it: a jump of ``max_strain``
        along the path from the last parent (module doc, "Restarts"), or why none can be
        made. The new search keeps this one's nearest relaxed trial as its fallback."""
        parent = self.parents[-1]
        self.sim._engine.import_state(parent.state)
        fresh = _Search(self.sim, self.log, self.stage, self.target, self.path, self.window,
                        self.resolution, self.cfg, self.stall_limit, self.unrelaxed_limit)
        fresh.best = self.best
        return fresh, fresh.jump(parent.x + self.d * self.cfg.max_strain, kind="restart")


def _approach(sim: Simulation, log: _Log, target: float, path: str,
              cfg: _Settings) -> _Search:
    """The search for a relaxed state within a factor 10 of P* on the parent's side, against
    ``path`` (module doc)."""
    if path == "loading":
        aim, window = APPROACH_AIM * target, (target / APPROACH_FACTOR, target)
    else:
        aim, window = target / APPROACH_AIM, (target, target * APPROACH_FACTOR)
    return _Search(sim, log, "approach", aim, PATHS[1 - PATHS.index(path)], window,
                   APPROACH_RESOLUTION, cfg, stall_limit=APPROACH_STALLS)


def reach_pressure(sim: Simulation, pressure: float, *, path: str = "loading",
                   tolerance: float = 0.01, ftol: float = 1e-9, max_steps: int = 200_000,
                   max_trials: int = 60, max_strain: float = 0.02, first_strain: float = 1e-3,
                   max_volume_fraction: float = 0.9) -> TargetPressureResult:
    """Brings ``sim`` to a static state at pressure ``pressure`` = P* [Pa] (module doc).

    Args:
        sim: a periodic scene with a contact law; its box, positions and springs change,
            velocities end at zero (FIRE), the simulated time does not advance.
        pressure: P* [Pa], > 0.
        path: 'loading' (approach P* from below by compression) or 'unloading' (from above by
            decompression).
        tolerance: relative tolerance of |P − P*|/P*, in (0, 1).
        ftol: FIRE tolerance of every relaxation (criterion of
            :mod:`graindem.protocols.fire`), in (0, 1).
        max_steps: FIRE iterations per relaxation.
        max_trials: relaxations in all, the first one (of the given state) included.
        max_strain: largest jump in ln ν, in (0, 0.1).
        first_strain: first jump in ln ν from an unjammed parent, in (0, max_strain].
        max_volume_fraction: ν beyond which no compression goes, in (0, 1).
    """
    _check_sim(sim)
    target = _positive("pressure", pressure)
    if path not in PATHS:
        raise ValueError(f"path: = {path!r} is not one of {', '.join(map(repr, PATHS))}")
    tolerance = _positive("tolerance", tolerance, below=1.0)
    cfg = _Settings(
        ftol=_positive("ftol", ftol, below=1.0), max_steps=_count("max_steps", max_steps),
        max_trials=_count("max_trials", max_trials),
        max_strain=_positive("max_strain", max_strain, below=0.1),
        first_strain=_positive("first_strain", first_strain),
        max_volume_fraction=_positive("max_volume_fraction", max_volume_fraction, below=1.0),
        unjammed_pressure=UNJAMMED_PRESSURE * target)
    if cfg.first_strain > cfg.max_strain:
        raise ValueError(f"first_strain: = {first_strain!r} must not exceed max_strain = "
                         f"{max_strain!r}")
    start = time.perf_counter()
    log = _Log(rows=[])
    window = (target * (1.0 - tolerance), target * (1.0 + tolerance))
    search = _Search(sim, log, "search", target, path, window, BRACKET_RESOLUTION, cfg,
                     unrelaxed_limit=UNRELAXED_RUN)
    t: _Trial | str = search.relax("start")
    restarts = 0
    while True:
        if not search.met(t) and not search.parent_like(t):
            t = _approach(sim, log, target, path, cfg).run(t).trial
        end = search.run(t)
        if not end.stuck:
            break
        search, t = search.start_over()
        if isinstance(t, str):
            end = search.stop(f"{end.reason}; no restart: {t}", end.trial)
            break
        restarts += 1
    r = residual(sim)
    final = end.trial
    return TargetPressureResult(
        converged=end.converged, target=target, pressure=final.pressure,
        error=search.error(final), tolerance=tolerance, volume_fraction=math.exp(final.x),
        relaxed=final.relaxed, criterion=r["criterion"], ftol=cfg.ftol, path=path,
        trials=len(log.rows), restarts=restarts, relaxation_steps=log.steps,
        reason=end.reason, wall_time=time.perf_counter() - start,
        history=pl.DataFrame(log.rows))
