#!/usr/bin/env python3
"""Independent scipy reference for the airloop case "§14 Double Bellows, IEAR, 1 kHz".

This is what a user would write with scipy instead of using airloop. It serves two purposes:
a speed baseline for the Rust engine, and an independent cross-check of the physics (it shares
no code with the Rust crates; formulas are re-typed from docs/model.md, including the ISO 6358
law with its laminar region (§5); equation numbers refer to the paper's Supporting Information).

Two ways of driving solve_ivp:

  --mode sampled   one solve_ivp(RK45) call per 1 ms controller interval; the valve open degree
                   Γ(t) is evaluated exactly inside the RHS (kinks are not stepped onto, the
                   error control has to cope). The straightforward translation of a 1 kHz loop.
  --mode events    long solve_ivp segments that end at valve kinks (S40/S41 kink times are known
                   in advance) or at a terminal event on a watched controller threshold. By default
                   the controller still acts at the first 1 kHz sample instant at or after the
                   crossing, so it simulates the *same* sampled controller as --mode sampled;
                   --act-at-crossing makes it act at the crossing instant instead (docs/model.md §8.4).

Units inside: SI, absolute pressure Pa. Output: one JSON object on stdout.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time

import numpy as np
from scipy.integrate import solve_ivp

# --- Constants (docs/model.md §2) -------------------------------------------------------------
P_A = 101325.0  # Pa
T_GAS = 293.15  # K
R_S = 287.05  # J/(kg K)
RT = R_S * T_GAS
RHO_N = P_A / RT  # kg/m³, normal (ANR) density

# --- Case parameters (docs/model.md §14) ------------------------------------------------------
V_TANK = 1e-3  # m³, rigid 1 L tank
BELLOWS_R = 7.35e-3  # m, geometric mean tube radius
BELLOWS_S = 10e-3  # m, eccentricity
BELLOWS_L = 150e-3  # m, central axis length
BELLOWS_K = 400.0  # N/m, tube stiffness
V0_CHAMBER = math.pi * BELLOWS_R**2 * BELLOWS_L  # S27/S28 volume at p1 = p2
C2 = (math.pi**2 * BELLOWS_R**4 * BELLOWS_S**2) / (
    2.0 * BELLOWS_K * (BELLOWS_S**2 + BELLOWS_R**2)
)  # m³/Pa, S27/S28

ISO_C = 0.15e-8  # m³/(s Pa): 0.15 dm³/(s bar), 1 dm³/(s bar) = 1e-8 m³/(s Pa)
ISO_B = 0.3
ISO_M = 0.5
ISO_R_LAM = 0.995
TAU_ON = 0.2  # s
TAU_OFF = 0.2  # s

PUMP_FREE_MASS_FLOW = RHO_N * 3e-3 / 60.0  # kg/s: 3 L/min ANR free flow
PUMP_ZERO_GAUGE = 200e3  # Pa gauge at which the pump flow reaches zero
PUMP_ON_BELOW = P_A + 120e3  # hysteresis: switch on when p_t < this
PUMP_OFF_ABOVE = P_A + 125e3  # switch off when p_t > this

P_HIGH = P_A + 75e3
P_LOW = P_A + 10e3
DELTA_P = 10e3
SAMPLE_H = 1e-3  # s, 1 kHz controller

RTOL = 1e-6
ATOL = 1.0  # Pa

# Node indices of the state vector y = [p_tank, p_c1, p_c2] (absolute Pa).
TANK, C1, C2_NODE = 0, 1, 2
ATM = -1  # pseudo node: the atmosphere at P_A

# Valves: (name, node a, node b). Flow runs from the higher to the lower pressure either way.
VALVES = [
    ("inlet1", TANK, C1),
    ("inlet2", TANK, C2_NODE),
    ("outlet1", C1, ATM),
    ("outlet2", C2_NODE, ATM),
    ("link21", C2_NODE, C1),
    ("link12", C1, C2_NODE),
]
INLET1, INLET2, OUTLET1, OUTLET2, LINK21, LINK12 = range(6)


class ModelError(RuntimeError):
    """A state outside the model's validity (non-positive volume, singular S11 matrix)."""


# --- Flow law (ISO 6358, docs/model.md §5) ----------------------------------------------------
_Q_LAM_FACTOR = (1.0 - ((ISO_R_LAM - ISO_B) / (1.0 - ISO_B)) ** 2) ** ISO_M


def iso_mass_flow(p_hi: float, p_lo: float) -> float:
    """Mass flow kg/s from p_hi to p_lo (p_hi >= p_lo > 0), fully open valve."""
    q_choked = ISO_C * RHO_N * p_hi
    r = p_lo / p_hi
    if r <= ISO_B:
        return q_choked
    if r <= ISO_R_LAM:
        u = (r - ISO_B) / (1.0 - ISO_B)
        return q_choked * (1.0 - u * u) ** ISO_M
    # Laminar region: linear to zero at r = 1 so the flow crosses zero smoothly.
    return q_choked * _Q_LAM_FACTOR * (1.0 - r) / (1.0 - ISO_R_LAM)


def signed_flow(pa: float, pb: float) -> float:
    """Mass flow kg/s from a to b (negative if it runs from b to a)."""
    if pa >= pb:
        return iso_mass_flow(pa, pb) if pa > pb else 0.0
    return -iso_mass_flow(pb, pa)


# --- Valve open degree (S40/S41) --------------------------------------------------------------
class Valve:
    """Command ON/OFF and the piecewise-linear open degree Γ(t) of S40/S41."""

    __slots__ = ("cmd", "t_c", "g_c", "t_ramp", "t_settle")

    def __init__(self) -> None:
        self.cmd = False
        self.t_c = -math.inf
        self.g_c = 0.0
        self.t_ramp = -math.inf  # end of the dead time: the ramp starts here
        self.t_settle = -math.inf  # Γ reaches its end value (0 or 1) here

    def gamma(self, t: float) -> float:
        if t >= self.t_settle:
            return 1.0 if self.cmd else 0.0
        if t < self.t_ramp:
            return self.g_c
        if self.cmd:  # S41, OFF→ON: rises at 1/τ_ON after a dead time Γ_c·τ_OFF
            return min(1.0, self.g_c + (t - self.t_ramp) / TAU_ON)
        # S40, ON→OFF: falls at 1/τ_OFF after a dead time (1 − Γ_c)·τ_ON
        return max(0.0, self.g_c - (t - self.t_ramp) / TAU_OFF)

    def command(self, t: float, on: bool) -> bool:
        """Sets the command at time t; returns True if it changed."""
        if on == self.cmd:
            return False
        g_c = self.gamma(t)
        self.cmd = on
        self.t_c = t
        self.g_c = g_c
        if on:
            self.t_ramp = t + g_c * TAU_OFF
            self.t_settle = self.t_ramp + (1.0 - g_c) * TAU_ON
        else:
            self.t_ramp = t + (1.0 - g_c) * TAU_ON
            self.t_settle = self.t_ramp + g_c * TAU_OFF
        return True

    def kinks_after(self, t: float) -> list[float]:
        return [k for k in (self.t_ramp, self.t_settle) if k > t]


# --- Pressure dynamics (S11 with the Double Bellows S27/S28) ---------------------------------
class Plant:
    def __init__(self, valves: list[Valve], track_mass: bool) -> None:
        self.valves = valves
        self.pump_on = False
        self.track_mass = track_mass
        self.rhs_calls = 0

    def rhs(self, t: float, y):
        self.rhs_calls += 1
        p_t, p1, p2 = y[0], y[1], y[2]
        v = self.valves
        g_in1 = v[INLET1].gamma(t)
        g_in2 = v[INLET2].gamma(t)
        g_out1 = v[OUTLET1].gamma(t)
        g_out2 = v[OUTLET2].gamma(t)
        g_link = v[LINK21].gamma(t) + v[LINK12].gamma(t)  # two parallel c1–c2 passages

        q_in1 = g_in1 * signed_flow(p_t, p1) if g_in1 > 0.0 else 0.0
        q_in2 = g_in2 * signed_flow(p_t, p2) if g_in2 > 0.0 else 0.0
        q_out1 = g_out1 * signed_flow(p1, P_A) if g_out1 > 0.0 else 0.0
        q_out2 = g_out2 * signed_flow(p2, P_A) if g_out2 > 0.0 else 0.0
        q_21 = g_link * signed_flow(p2, p1) if g_link > 0.0 else 0.0  # c2 → c1

        q_pump = 0.0
        if self.pump_on:
            q_pump = PUMP_FREE_MASS_FLOW * max(0.0, 1.0 - (p_t - P_A) / PUMP_ZERO_GAUGE)

        q_t = q_pump - q_in1 - q_in2
        q_1 = q_in1 - q_out1 + q_21
        q_2 = q_in2 - q_out2 - q_21

        # S27/S28: V1,2 = V0 ± c2 (p1 − p2); constant Jacobian ±c2.
        dv = C2 * (p1 - p2)
        v1 = V0_CHAMBER + dv
        v2 = V0_CHAMBER - dv
        if v1 <= 0.0 or v2 <= 0.0:
            raise ModelError(f"chamber volume not positive at t={t} s: V1={v1} m³, V2={v2} m³")
        # S11 chamber block: [[V1 + p1 c2, −p1 c2], [−p2 c2, V2 + p2 c2]] · dp/dt = R_s T · Q
        a11 = v1 + p1 * C2
        a12 = -p1 * C2
        a21 = -p2 * C2
        a22 = v2 + p2 * C2
        det = a11 * a22 - a12 * a21
        if not det > 0.0:
            raise ModelError(f"S11 matrix singular at t={t} s: det={det}")
        b1 = RT * q_1
        b2 = RT * q_2
        dp1 = (a22 * b1 - a12 * b2) / det
        dp2 = (a11 * b2 - a21 * b1) / det
        dpt = RT * q_t / V_TANK  # rigid tank
        if self.track_mass:
            # Quadratures for the mass balance check: pumped mass, and net mass to atmosphere.
            return [dpt, dp1, dp2, q_pump, q_out1 + q_out2]
        return [dpt, dp1, dp2]


def air_mass(y) -> float:
    dv = C2 * (y[1] - y[2])
    return (y[0] * V_TANK + y[1] * (V0_CHAMBER + dv) + y[2] * (V0_CHAMBER - dv)) / RT


# --- Controller (docs/model.md §8, INFERRED phase semantics) ----------------------------------
# A condition is (kind, i, j, threshold): kind "ge": p_i >= a, "le": p_i <= a, "dle": p_i − p_j <= a.
def margin(cond, y) -> float:
    kind, i, j, a = cond
    if kind == "ge":
        return y[i] - a
    if kind == "le":
        return a - y[i]
    return a - (y[i] - y[j])


def phases_for(mechanism: str):
    recirc_21 = [(LINK21, ("dle", C2_NODE, C1, DELTA_P))]
    up_1 = [(INLET1, ("ge", C1, None, P_HIGH)), (OUTLET2, ("le", C2_NODE, None, P_LOW))]
    recirc_12 = [(LINK12, ("dle", C1, C2_NODE, DELTA_P))]
    up_2 = [(INLET2, ("ge", C2_NODE, None, P_HIGH)), (OUTLET1, ("le", C1, None, P_LOW))]
    if mechanism == "iear":
        return [recirc_21, up_1, recirc_12, up_2]
    if mechanism == "dido":
        return [up_1, up_2]
    raise ValueError(f"mechanism must be 'iear' or 'dido', got {mechanism!r}")


PUMP_ON_COND = ("le", TANK, None, PUMP_ON_BELOW)  # watched while the pump is off
PUMP_OFF_COND = ("ge", TANK, None, PUMP_OFF_ABOVE)  # watched while the pump is on


class Controller:
    def __init__(self, mechanism: str) -> None:
        self.phases = phases_for(mechanism)
        self.phase = 0
        self.done = [False] * len(self.phases[0])
        self.cycles = 0
        self.cycle_ends: list[float] = []
        self.pump = False

    def update(self, t: float, y, forced=()) -> None:
        """One controller sample: pump hysteresis, then phase logic. `forced` lists conditions
        an event located exactly on their threshold (treated as holding, act-at-crossing mode)."""
        if y[TANK] < PUMP_ON_BELOW or PUMP_ON_COND in forced:
            self.pump = True
        elif y[TANK] > PUMP_OFF_ABOVE or PUMP_OFF_COND in forced:
            self.pump = False
        # A phase whose actions are all done completes at once and the next one starts in the
        # same sample; bounded so that a cycle of phases that all hold cannot loop forever.
        for _ in range(len(self.phases) + 1):
            actions = self.phases[self.phase]
            for k, (_, cond) in enumerate(actions):
                if not self.done[k] and (cond in forced or margin(cond, y) >= 0.0):
                    self.done[k] = True
            if not all(self.done):
                break
            self.phase += 1
            if self.phase == len(self.phases):
                self.phase = 0
                self.cycles += 1
                self.cycle_ends.append(t)
            self.done = [False] * len(self.phases[self.phase])

    def valve_commands(self) -> list[bool]:
        on = [False] * len(VALVES)
        for k, (valve, _) in enumerate(self.phases[self.phase]):
            if not self.done[k]:
                on[valve] = True
        return on

    def watched(self):
        conds = [cond for k, (_, cond) in enumerate(self.phases[self.phase]) if not self.done[k]]
        conds.append(PUMP_OFF_COND if self.pump else PUMP_ON_COND)
        return conds


def apply(ctrl: Controller, plant: Plant, valves: list[Valve], t: float) -> None:
    for valve, on in zip(valves, ctrl.valve_commands()):
        valve.command(t, on)
    plant.pump_on = ctrl.pump


# --- Drivers ----------------------------------------------------------------------------------
def initial_state(track_mass: bool):
    y = [P_A + 125e3, P_A, P_A]
    return y + [0.0, 0.0] if track_mass else y


def run_sampled(ctrl, plant, valves, duration, samples):
    n = int(round(duration / SAMPLE_H))
    y = np.array(initial_state(plant.track_mass), dtype=float)
    ivp_calls = 0
    for k in range(n):
        t0 = k * SAMPLE_H
        samples[k] = y[0]
        ctrl.update(t0, y)
        apply(ctrl, plant, valves, t0)
        sol = solve_ivp(plant.rhs, (t0, (k + 1) * SAMPLE_H), y, method="RK45", rtol=RTOL, atol=ATOL)
        ivp_calls += 1
        if sol.status < 0:
            raise ModelError(f"solve_ivp failed at t={t0} s: {sol.message}")
        y = sol.y[:, -1]
    samples[n] = y[0]
    # The controller also samples at t = duration, so a cycle ending exactly then is counted.
    ctrl.update(n * SAMPLE_H, y)
    return y, ivp_calls


class _Event:
    """A terminal event on a controller condition: fires when its margin rises through 0."""

    __slots__ = ("cond", "terminal", "direction")

    def __init__(self, cond) -> None:
        self.cond = cond
        self.terminal = True
        self.direction = 1.0

    def __call__(self, t, y):
        return margin(self.cond, y)


def run_events(ctrl, plant, valves, duration, samples, act_at_crossing):
    y = np.array(initial_state(plant.track_mass), dtype=float)
    t = 0.0
    n_end = int(round(duration / SAMPLE_H))
    samples[0] = y[0]
    ctrl.update(0.0, y)
    apply(ctrl, plant, valves, 0.0)
    k_last = 0  # sample index of the latest controller action
    pending = None  # sample index at which the controller acts next (an event was located)
    ivp_calls = 0
    tiny = 1e-12
    while t < duration - tiny:
        t_end = duration
        for valve in valves:
            for kink in valve.kinks_after(t + tiny):
                t_end = min(t_end, kink)
        if pending is not None:
            t_end = min(t_end, pending * SAMPLE_H)
        # Record the 1 kHz sample grid inside this segment (for the tank mean), as a log would.
        k_a = int(math.ceil(t / SAMPLE_H - 1e-6))
        if abs(k_a * SAMPLE_H - t) <= 1e-9:  # the segment starts on a sample instant
            samples[k_a] = y[0]
            k_a += 1
        k_b = min(int(math.floor(t_end / SAMPLE_H + 1e-6)), n_end)
        ks = list(range(k_a, k_b + 1))
        t_eval = [min(k * SAMPLE_H, t_end) for k in ks]
        if not t_eval or t_end - t_eval[-1] > tiny:
            t_eval.append(t_end)
        events = [] if pending is not None else [_Event(c) for c in ctrl.watched()]
        sol = solve_ivp(
            plant.rhs, (t, t_end), y, method="RK45", rtol=RTOL, atol=ATOL,
            t_eval=t_eval, events=events or None,
        )
        ivp_calls += 1
        if sol.status < 0:
            raise ModelError(f"solve_ivp failed at t={t} s: {sol.message}")
        if len(sol.t):
            for k, pt in zip(ks, sol.y[0]):
                samples[k] = pt
        if sol.status == 1:  # a terminal event: a watched condition became true
            fired = [ev.cond for ev, te in zip(events, sol.t_events) if len(te)]
            i = next(i for i, te in enumerate(sol.t_events) if len(te))
            t = float(sol.t_events[i][0])
            y = sol.y_events[i][0].copy()
            if act_at_crossing:
                ctrl.update(t, y, forced=fired)
                apply(ctrl, plant, valves, t)
            else:
                # A sampled controller first sees the crossing at the next sample instant.
                k = max(int(math.ceil(t / SAMPLE_H - 1e-6)), k_last + 1)
                if abs(k * SAMPLE_H - t) <= tiny:
                    ctrl.update(t, y)
                    apply(ctrl, plant, valves, t)
                    k_last = k
                else:
                    pending = k
            continue
        t = t_end
        y = sol.y[:, -1].copy()
        if pending is not None and abs(t - pending * SAMPLE_H) <= tiny:
            ctrl.update(t, y)
            apply(ctrl, plant, valves, t)
            k_last, pending = pending, None
    if not act_at_crossing:
        ctrl.update(duration, y)
    return y, ivp_calls


def self_check() -> None:
    """Asserts on the re-typed formulas; each can fail if a formula is mistyped."""
    # S41 then S40: opening from closed takes τ_ON; a close commanded half way holds Γ for
    # (1 − Γ_c)·τ_ON, then falls at 1/τ_OFF.
    v = Valve()
    v.command(0.0, True)
    assert abs(v.gamma(0.1) - 0.5) < 1e-12 and v.gamma(0.2) == 1.0
    v.command(0.05, False)  # Γ_c = 0.25: dead time 0.15 s, then 0.05 s of fall
    assert abs(v.gamma(0.19) - 0.25) < 1e-12
    assert abs(v.gamma(0.225) - 0.125) < 1e-12 and v.gamma(0.26) == 0.0
    assert v.kinks_after(0.05) == [v.t_ramp, v.t_settle] and abs(v.t_settle - 0.25) < 1e-12
    v.command(0.21, True)  # Γ_c = 0.2: dead time Γ_c·τ_OFF = 0.04 s, then rise at 1/τ_ON
    assert abs(v.gamma(0.249) - 0.2) < 1e-12 and abs(v.gamma(0.35) - 0.7) < 1e-12
    # ISO 6358: choked value, continuity at b and at r_lam, zero at r = 1, no backflow sign error.
    p = 200e3
    assert abs(iso_mass_flow(p, 0.2 * p) - ISO_C * RHO_N * p) < 1e-18
    for r in (ISO_B, ISO_R_LAM):
        lo, hi = iso_mass_flow(p, (r - 1e-9) * p), iso_mass_flow(p, (r + 1e-9) * p)
        assert abs(lo - hi) < 1e-6 * ISO_C * RHO_N * p, (r, lo, hi)
    assert iso_mass_flow(p, p) == 0.0 and signed_flow(1e5, 2e5) == -iso_mass_flow(2e5, 1e5)
    # S11: the 2×2 solve satisfies the full matrix equation; the rigid tank obeys dp = RT Q / V.
    valves = [Valve() for _ in VALVES]
    for i in (INLET1, OUTLET2, LINK21):
        valves[i].command(-1.0, True)
    plant = Plant(valves, False)
    plant.pump_on = True
    y = [P_A + 90e3, P_A + 40e3, P_A + 60e3]
    dp = plant.rhs(0.0, y)
    dv = C2 * (y[1] - y[2])
    m = np.array([[V0_CHAMBER + dv + y[1] * C2, -y[1] * C2],
                  [-y[2] * C2, V0_CHAMBER - dv + y[2] * C2]])
    q1 = signed_flow(y[0], y[1]) + signed_flow(y[2], y[1])
    q2 = -signed_flow(y[2], P_A) - signed_flow(y[2], y[1])
    assert np.allclose(m @ dp[1:], RT * np.array([q1, q2]), rtol=1e-12, atol=0.0)
    q_t = PUMP_FREE_MASS_FLOW * (1 - 90e3 / PUMP_ZERO_GAUGE) - signed_flow(y[0], y[1])
    assert abs(dp[0] - RT * q_t / V_TANK) <= 1e-12 * abs(dp[0])
    # Mass rate of the chamber pair equals the net inflow: d(pV)/dt = RT·Q summed (S11 rows).
    dm = (dp[1] * (V0_CHAMBER + dv) + y[1] * C2 * (dp[1] - dp[2])
          + dp[2] * (V0_CHAMBER - dv) - y[2] * C2 * (dp[1] - dp[2])) / RT
    assert abs(dm - (q1 + q2)) <= 1e-12 * abs(q1) + 1e-20


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--mode", choices=["sampled", "events"], default="events")
    ap.add_argument("--mechanism", choices=["iear", "dido"], default="iear")
    ap.add_argument("--dido", action="store_true", help="shorthand for --mechanism dido")
    ap.add_argument("--duration", type=float, default=60.0, help="simulated time, s (default 60)")
    ap.add_argument("--window", type=float, default=20.0,
                    help="steady-state window at the end of the run, s (default 20)")
    ap.add_argument("--act-at-crossing", action="store_true",
                    help="events mode: controller acts at the exact crossing, not the next sample")
    ap.add_argument("--check-mass", action="store_true",
                    help="integrate pump and vent mass too and report the mass balance error")
    ap.add_argument("--self-check", action="store_true",
                    help="check the re-typed formulas (valve, flow law, S11 solve) and exit")
    args = ap.parse_args(argv)
    if args.self_check:
        self_check()
        print(json.dumps({"self_check": "ok"}))
        return 0
    mechanism = "dido" if args.dido else args.mechanism
    if not (args.duration > 0.0 and math.isfinite(args.duration)):
        ap.error(f"--duration must be a positive finite number of seconds, got {args.duration}")
    if abs(args.duration / SAMPLE_H - round(args.duration / SAMPLE_H)) > 1e-6:
        ap.error(f"--duration must be a whole number of 1 ms samples, got {args.duration}")
    if not args.window > 0.0:
        ap.error(f"--window must be positive, got {args.window}")
    if args.act_at_crossing and args.mode != "events":
        ap.error("--act-at-crossing applies only to --mode events")

    valves = [Valve() for _ in VALVES]
    plant = Plant(valves, args.check_mass)
    ctrl = Controller(mechanism)
    n = int(round(args.duration / SAMPLE_H))
    samples = np.full(n + 1, np.nan)

    wall0 = time.perf_counter()
    if args.mode == "sampled":
        y, ivp_calls = run_sampled(ctrl, plant, valves, args.duration, samples)
    else:
        y, ivp_calls = run_events(ctrl, plant, valves, args.duration, samples, args.act_at_crossing)
    wall = time.perf_counter() - wall0

    w0 = max(0.0, args.duration - args.window)
    ends = [te for te in ctrl.cycle_ends if w0 - 1e-9 <= te <= args.duration + 1e-9]
    freq = (len(ends) - 1) / (ends[-1] - ends[0]) if len(ends) >= 2 and ends[-1] > ends[0] else None
    k0 = int(round(w0 / SAMPLE_H))
    win = samples[k0:]
    if np.isnan(win).any():
        raise ModelError("internal: a 1 kHz sample of the tank pressure was not recorded")
    tank_mean = float(np.trapezoid(win, dx=SAMPLE_H) / (SAMPLE_H * (len(win) - 1)))

    out = {
        "mode": args.mode + ("-crossing" if args.act_at_crossing else ""),
        "mechanism": mechanism,
        "sim_s": args.duration,
        "window_s": [w0, args.duration],
        "wall_s": wall,
        "cycles": ctrl.cycles,
        "cycles_in_window": len(ends),
        "frequency_hz": freq,
        "tank_mean_kpa": (tank_mean - P_A) / 1e3,
        "final_kpa": {"tank": (y[0] - P_A) / 1e3, "c1": (y[1] - P_A) / 1e3, "c2": (y[2] - P_A) / 1e3},
        "rhs_calls": plant.rhs_calls,
        "ivp_calls": ivp_calls,
        "python": sys.version.split()[0],
    }
    if args.check_mass:
        m0 = air_mass(initial_state(False))
        expected = m0 + y[3] - y[4]
        out["mass_balance_rel_err"] = float((air_mass(y[:3]) - expected) / expected)
    print(json.dumps(out))
    return 0


if __name__ == "__main__":
    try:
        sys.exit(main())
    except ModelError as e:
        print(f"error: {e}", file=sys.stderr)
        sys.exit(2)
