"""airloop: the air supply of multi-chamber soft pneumatic actuators, from Python.

The engine is airloop's Rust one (``airloop._core``); this package gives it Python shapes:
systems you load and edit, result objects whose indicators are attributes, traces as numpy
arrays, tables for pandas / polars / pyarrow, a co-simulation handle and a gymnasium
environment (``airloop.gym``).

Units: inputs take a string with a unit as in a system file (``"75 kPa"``, ``"0.2 s"``,
``"1 L"``) or a plain number in SI (pressures are then gauge Pa, as in the file's text).
Outputs follow the CLI's JSON contract: pressures in the rows are gauge kPa; traces are SI
with absolute pressure (``Trace.p_abs_pa``; ``Trace.p_gauge_kpa`` for plots).

Example::

    import airloop
    s = airloop.load("double_bellows")
    s.set("controller.p_high", "80 kPa")          # validated as in a system file
    r = s.run(mechanism="iear", trace=True)
    print(r.frequency_hz, r.energy_mwh_per_cycle)
    r.trace.to_pandas().plot(x="t_s", y=["p_c1_kpa", "p_c2_kpa"])
    print(s.compare())                            # DIDO vs IEAR, the CLI's table
    table = s.sweep(p_high=["50 kPa", "75 kPa", "100 kPa"], dp=["5 kPa", "10 kPa"])
    df = table.to_pandas()
"""

from __future__ import annotations

import json
import os
from typing import Any, Dict, Iterable, List, Mapping, Optional, Sequence, Union

import numpy as np

from . import _core
from ._core import ConfigError, SimulationError, embedded

__all__ = [
    "ConfigError",
    "SimulationError",
    "System",
    "Run",
    "Trace",
    "Table",
    "Comparison",
    "Cosim",
    "embedded",
    "load",
    "from_toml",
    "from_dict",
    "run",
    "compare",
    "sweep",
    "analyze",
    "ROW_FIELDS",
]

__version__ = _core.__version__

Quantity = Union[str, float, int]

#: The fields of a result row: the CLI's ``--json`` contract (lab's ``ResultRow``), in order.
ROW_FIELDS = (
    "mechanism",
    "p_high_kpa",
    "p_low_kpa",
    "dp_kpa",
    "steady",
    "frequency_hz",
    "tank_pressure_kpa",
    "valves_on_avg",
    "valve_power_w",
    "pump_power_w",
    "power_w",
    "energy_mwh_per_cycle",
    "exergy_supplied_mwh_per_cycle",
    "exergy_recirculated_mwh_per_cycle",
    "exergy_exhaust_lost_mwh_per_cycle",
    "window_s",
    "cycles",
    "note",
)

_STR_FIELDS = {"mechanism", "note"}
_BOOL_FIELDS = {"steady"}
_INT_FIELDS = {"cycles"}


class Table:
    """Columns of equal length: numpy arrays (float, bool, int) or object arrays of str.

    ``table["frequency_hz"]`` is a column, ``len(table)`` the number of rows,
    ``table.rows()`` a list of dicts. ``to_pandas()``, ``to_polars()`` and the Arrow
    PyCapsule stream (``__arrow_c_stream__``, needs pyarrow) hand it to those libraries.
    """

    def __init__(self, columns: Mapping[str, np.ndarray]):
        self._cols: Dict[str, np.ndarray] = dict(columns)
        lengths = {len(c) for c in self._cols.values()}
        if len(lengths) > 1:
            raise ValueError(f"columns of different lengths: {sorted(lengths)}")

    @classmethod
    def from_rows(cls, rows: Sequence[Mapping[str, Any]], fields: Sequence[str] = ROW_FIELDS) -> "Table":
        cols: Dict[str, np.ndarray] = {}
        for f in fields:
            vals = [r.get(f) for r in rows]
            if f in _STR_FIELDS:
                cols[f] = np.array(vals, dtype=object)
            elif f in _BOOL_FIELDS:
                cols[f] = np.array([bool(v) for v in vals], dtype=bool)
            elif f in _INT_FIELDS:
                cols[f] = np.array([0 if v is None else int(v) for v in vals], dtype=np.int64)
            else:
                # JSON has no NaN: the contract's null is NaN here.
                cols[f] = np.array([np.nan if v is None else float(v) for v in vals], dtype=float)
        return cls(cols)

    @property
    def columns(self) -> List[str]:
        return list(self._cols)

    def __len__(self) -> int:
        return len(next(iter(self._cols.values()))) if self._cols else 0

    def __getitem__(self, name: str) -> np.ndarray:
        return self._cols[name]

    def __contains__(self, name: object) -> bool:
        return name in self._cols

    def rows(self) -> List[Dict[str, Any]]:
        return [{k: _py(v[i]) for k, v in self._cols.items()} for i in range(len(self))]

    def to_dict(self) -> Dict[str, np.ndarray]:
        return dict(self._cols)

    def to_pandas(self):
        """A ``pandas.DataFrame`` (pandas must be installed)."""
        import pandas as pd

        return pd.DataFrame(self._cols)

    def to_polars(self):
        """A ``polars.DataFrame`` (polars must be installed)."""
        import polars as pl

        return pl.DataFrame({k: (list(v) if v.dtype == object else v) for k, v in self._cols.items()})

    def to_arrow(self):
        """A ``pyarrow.Table`` (pyarrow must be installed)."""
        import pyarrow as pa

        return pa.table({k: (list(v) if v.dtype == object else v) for k, v in self._cols.items()})

    def __arrow_c_stream__(self, requested_schema=None):
        """The Arrow PyCapsule stream interface (through pyarrow)."""
        return self.to_arrow().__arrow_c_stream__(requested_schema)

    def __repr__(self) -> str:
        return f"Table({len(self)} rows × {len(self._cols)} columns: {', '.join(self._cols)})"


def _py(v: Any) -> Any:
    return v.item() if isinstance(v, np.generic) else v


class Trace:
    """Every sample of a run, as numpy arrays over ``t_s`` (SI, absolute pressure).

    Arrays (n samples): ``t_s``; ``p_abs_pa`` (n × nodes), ``volume_m3`` (n × nodes),
    ``theta_rad`` (n × actuators), ``gamma`` (n × valves, open degree Γ), ``command``
    (n × valves, bool), ``pump_on`` (bool), ``pump_power_w``, ``valve_power_w``,
    ``power_w`` (their sum), ``flow_kg_s`` (n × passages, signed). The names of the columns:
    ``node_names``, ``valve_names``, ``actuator_names``, ``passage_names``.
    """

    def __init__(self, native: "_core.RunResult", names: Dict[str, Any], p_atm_pa: float):
        self._native = native
        self._n: int = names["n"]
        self.node_names: List[str] = names["node_names"]
        self.valve_names: List[str] = names["valve_names"]
        self.actuator_names: List[str] = names["actuator_names"]
        self.passage_names: List[str] = names["passage_names"]
        self.p_atm_pa = p_atm_pa
        self._cache: Dict[str, np.ndarray] = {}

    def _signal(self, key: str, k: Optional[int] = None, dtype=np.float64) -> np.ndarray:
        # One copy of the engine's samples into a buffer numpy views: no Python object per
        # sample. Matrices arrive column by column and are viewed as (sample × column).
        a = self._cache.get(key)
        if a is None:
            a = np.frombuffer(self._native.trace_column(key), dtype=dtype)
            if k is not None:
                a = a.reshape(k, self._n).T
            self._cache[key] = a
        return a

    t_s = property(lambda self: self._signal("t_s"), doc="Time, s.")
    p_abs_pa = property(lambda self: self._signal("p_abs_pa", len(self.node_names)), doc="Absolute pressures, Pa (n × nodes).")
    volume_m3 = property(lambda self: self._signal("volume_m3", len(self.node_names)), doc="Volumes, m³ (n × nodes).")
    theta_rad = property(lambda self: self._signal("theta_rad", len(self.actuator_names)), doc="Bending angles θ, rad (n × actuators).")
    gamma = property(lambda self: self._signal("gamma", len(self.valve_names)), doc="Open degrees Γ (n × valves).")
    command = property(lambda self: self._signal("command", len(self.valve_names), np.bool_), doc="Valve commands (n × valves).")
    pump_on = property(lambda self: self._signal("pump_on", None, np.bool_), doc="Pump command.")
    pump_power_w = property(lambda self: self._signal("pump_power_w"), doc="Pump electric power, W.")
    valve_power_w = property(lambda self: self._signal("valve_power_w"), doc="Valve electric power, W.")
    flow_kg_s = property(lambda self: self._signal("passage_flow_kg_s", len(self.passage_names)), doc="Mass flow of each passage, kg/s (n × passages, signed).")

    def __len__(self) -> int:
        return self._n

    @property
    def power_w(self) -> np.ndarray:
        """System power P = P_valves + P_pump, W."""
        return self.pump_power_w + self.valve_power_w

    @property
    def p_gauge_kpa(self) -> np.ndarray:
        """Pressures gauge, kPa (n × nodes): for plots, as the paper's figures."""
        return (self.p_abs_pa - self.p_atm_pa) / 1e3

    def pressure(self, node: str) -> np.ndarray:
        """Absolute pressure of one node, Pa."""
        return self.p_abs_pa[:, self.node_names.index(node)]

    def columns(self) -> Dict[str, np.ndarray]:
        """Named 1-D columns, the measured-log names of ``airloop analyze`` where they exist."""
        cols: Dict[str, np.ndarray] = {"t_s": self.t_s}
        g = self.p_gauge_kpa
        for j, n in enumerate(self.node_names):
            cols[f"p_{n}_kpa"] = g[:, j]
        for j, n in enumerate(self.node_names):
            cols[f"volume_{n}_m3"] = self.volume_m3[:, j]
        for j, n in enumerate(self.actuator_names):
            cols[f"theta_{n}_rad"] = self.theta_rad[:, j]
        for j, n in enumerate(self.valve_names):
            cols[f"valve_{n}"] = self.command[:, j]
        for j, n in enumerate(self.valve_names):
            cols[f"gamma_{n}"] = self.gamma[:, j]
        for j, n in enumerate(self.passage_names):
            cols[f"flow_{n}_kg_s"] = self.flow_kg_s[:, j]
        cols["pump"] = self.pump_on
        cols["pump_power_w"] = self.pump_power_w
        cols["valve_power_w"] = self.valve_power_w
        return cols

    def table(self) -> Table:
        return Table(self.columns())

    def to_pandas(self):
        """A ``pandas.DataFrame`` with one column per signal (pressures gauge kPa)."""
        return self.table().to_pandas()

    def to_polars(self):
        return self.table().to_polars()

    def __arrow_c_stream__(self, requested_schema=None):
        return self.table().__arrow_c_stream__(requested_schema)

    def __repr__(self) -> str:
        return f"Trace({len(self)} samples, {self.t_s[0] if len(self) else 0:.3f}..{self.t_s[-1] if len(self) else 0:.3f} s)"


class Run:
    """The result of one run. The JSON contract's fields are attributes (``frequency_hz``,
    ``energy_mwh_per_cycle``, …, see ``ROW_FIELDS``; pressures gauge kPa; NaN where the run
    gave no number, and then ``note`` says why); ``row`` is that dict, ``table()`` a one-row
    ``Table``, ``trace`` the samples (when run with ``trace=True``)."""

    def __init__(self, native: "_core.RunResult", p_atm_pa: float):
        self._native = native
        self._p_atm_pa = p_atm_pa
        raw = json.loads(native.row_json())
        self.row: Dict[str, Any] = {
            k: (np.nan if raw.get(k) is None and k not in ("dp_kpa", "note") else raw.get(k)) for k in ROW_FIELDS
        }
        self._trace: Optional[Trace] = None

    def __getattr__(self, name: str) -> Any:
        row = self.__dict__.get("row")
        if row is not None and name in row:
            return row[name]
        raise AttributeError(name)

    def __dir__(self):
        return list(super().__dir__()) + list(ROW_FIELDS)

    def json_row(self) -> Dict[str, Any]:
        """The row exactly as ``airloop run --json`` prints it (null for NaN)."""
        return json.loads(self._native.row_json())

    @property
    def trace(self) -> Optional[Trace]:
        if self._trace is None:
            names = self._native.trace_names()
            if names is not None:
                self._trace = Trace(self._native, names, self._p_atm_pa)
        return self._trace

    def table(self) -> Table:
        return Table.from_rows([self.row])

    def to_pandas(self):
        """The indicators as a one-row ``pandas.DataFrame``."""
        return self.table().to_pandas()

    def mass_account(self) -> Dict[str, Any]:
        """Air held, exchanged and pumped over the run, kg, and the imbalance."""
        return self._native.mass_account()

    def energy(self) -> Dict[str, Any]:
        return self._native.energy()

    @property
    def cycle_ends_s(self) -> np.ndarray:
        return np.asarray(self._native.cycle_ends_s())

    def __repr__(self) -> str:
        r = self.row
        return (
            f"Run({r['mechanism']}: f = {r['frequency_hz']:.3f} Hz, e = {r['energy_mwh_per_cycle']:.2f} mWh/cycle, "
            f"P = {r['power_w']:.2f} W, steady = {r['steady']})"
        )


class Comparison:
    """Runs of several mechanisms at one working point: ``runs`` by mechanism, ``table()``,
    ``to_pandas()``; ``str()`` is the CLI's compare table (Δ against DIDO)."""

    def __init__(self, runs: List[Run]):
        self.runs: Dict[str, Run] = {r.mechanism: r for r in runs}

    def __getitem__(self, mechanism: str) -> Run:
        return self.runs[mechanism]

    def table(self) -> Table:
        return Table.from_rows([r.row for r in self.runs.values()])

    def to_pandas(self):
        return self.table().to_pandas()

    def __str__(self) -> str:
        base = self.runs.get("dido")

        def delta(r: Run, k: str) -> str:
            if base is None or r is base:
                return ""
            b = base.row[k]
            return f"{(r.row[k] - b) / b * 100:+.1f} %" if b else ""

        head = (
            f"{'mechanism':<12} {'f (Hz)':>7} {'Δf':>9} {'p_tank (kPa)':>13} {'P (W)':>7} {'ΔP':>9} "
            f"{'e (mWh/cycle)':>14} {'Δe':>9}  steady"
        )
        lines = [head]
        for m, r in self.runs.items():
            w = r.row
            lines.append(
                f"{m.upper():<12} {w['frequency_hz']:>7.3f} {delta(r, 'frequency_hz'):>9} "
                f"{w['tank_pressure_kpa']:>13.1f} {w['power_w']:>7.2f} {delta(r, 'power_w'):>9} "
                f"{w['energy_mwh_per_cycle']:>14.2f} {delta(r, 'energy_mwh_per_cycle'):>9}  "
                f"{'yes' if w['steady'] else 'no'}"
            )
        if base is not None and len(self.runs) > 1:
            lines.append("(Δ: change against DIDO)")
        return "\n".join(lines)

    def __repr__(self) -> str:
        return str(self)


class System:
    """A system (network, layout, controller, run options), from an embedded name, a file or
    TOML text. Parameters change with ``set(path, value)``; every change is resolved and
    validated as the file would be, and raises ``ConfigError`` (nothing changes) if bad."""

    def __init__(self, native: "_core.System"):
        self._s = native

    # -- loading -------------------------------------------------------------------------
    @classmethod
    def load(cls, path_or_name: str) -> "System":
        """An embedded system (``airloop.embedded()``) or a system file."""
        return cls(_core.System.load(str(path_or_name)))

    @classmethod
    def from_toml(cls, text: str, label: str = "<string>") -> "System":
        return cls(_core.System.from_toml(text, label))

    @classmethod
    def from_dict(cls, d: Mapping[str, Any], label: str = "<dict>") -> "System":
        """A system from a dict of the system-file schema (what ``to_dict`` gives)."""
        return cls(_core.System.from_json(json.dumps(d), label))

    def to_dict(self) -> Dict[str, Any]:
        """The resolved system (SI, every default filled in) as a dict of the file schema."""
        return json.loads(self._s.resolved_json())

    def to_toml(self) -> str:
        """The system file with the edits made by ``set``."""
        return self._s.toml()

    def resolved_toml(self) -> str:
        return self._s.resolved_toml()

    def copy(self) -> "System":
        return System(_core.System.from_toml(self._s.toml(), self.name))

    def __getstate__(self):
        return {"toml": self._s.toml()}

    def __setstate__(self, state):
        self._s = _core.System.from_toml(state["toml"], "<pickle>")

    # -- parameters ----------------------------------------------------------------------
    def get(self, path: str) -> Any:
        """The value at ``path`` in the file (``"controller.p_high"``), or None if absent."""
        j = self._s.get_json(path)
        return None if j is None else json.loads(j)

    def set(self, path: str, value: Union[Quantity, bool]) -> "System":
        """Sets a parameter: ``s.set("controller.p_high", "75 kPa")``,
        ``s.set("valve_type.solenoid.tau_on", 0.1)`` (s), ``s.set("node.tank.volume", "2 L")``.
        Arrays of tables take an entry's name or index (``passage.inlet1``, ``node[0]``).
        A number is SI (pressures gauge Pa). Returns the system, for chaining."""
        self._s.set(path, value)
        return self

    def update(self, values: Mapping[str, Union[Quantity, bool]]) -> "System":
        for k, v in values.items():
            self.set(k, v)
        return self

    # -- facts ---------------------------------------------------------------------------
    name = property(lambda self: self._s.name)
    description = property(lambda self: self._s.description)
    mechanisms = property(lambda self: self._s.mechanisms, doc="Mechanisms the layout supports.")
    default_mechanism = property(lambda self: self._s.default_mechanism)
    nodes = property(lambda self: self._s.nodes)
    valves = property(lambda self: self._s.valves)
    passages = property(lambda self: self._s.passages)
    chambers = property(lambda self: self._s.chambers)
    tank = property(lambda self: self._s.tank)
    p_atm_pa = property(lambda self: self._s.p_atm_pa)
    duration_s = property(lambda self: self._s.duration_s)

    def __repr__(self) -> str:
        return f"System({self.name!r}: {self.description})"

    # -- experiments ---------------------------------------------------------------------
    def run(
        self,
        mechanism: Optional[str] = None,
        *,
        p_high: Optional[Quantity] = None,
        p_low: Optional[Quantity] = None,
        dp: Optional[Quantity] = None,
        duration: Optional[Quantity] = None,
        events: bool = False,
        trace: bool = False,
    ) -> Run:
        """One run, as ``airloop run SYSTEM --json``: the row equals the CLI's to the bit.
        The interpreter lock is released while it simulates."""
        r = self._s.run(mechanism, p_high, p_low, dp, duration, events, trace)
        return Run(r, self.p_atm_pa)

    def compare(
        self,
        mechanisms: Optional[Iterable[str]] = None,
        *,
        p_high: Optional[Quantity] = None,
        p_low: Optional[Quantity] = None,
        dp: Optional[Quantity] = None,
        duration: Optional[Quantity] = None,
        events: bool = False,
        trace: bool = False,
    ) -> Comparison:
        """Each mechanism (default: all the layout supports) at one working point, in parallel."""
        ms = None if mechanisms is None else [str(m) for m in mechanisms]
        rs = self._s.compare(ms, p_high, p_low, dp, duration, events, trace)
        return Comparison([Run(r, self.p_atm_pa) for r in rs])

    def sweep(
        self,
        p_high: Optional[Sequence[Quantity]] = None,
        dp: Optional[Sequence[Quantity]] = None,
        mechanisms: Optional[Iterable[str]] = None,
        *,
        p_low: Optional[Quantity] = None,
        duration: Optional[Quantity] = None,
        events: bool = False,
        jobs: Optional[int] = None,
        max_runs: int = 10_000,
        client: Any = None,
    ) -> Table:
        """Every mechanism × p_high × Δp (Δp only for recirculating mechanisms), in parallel in
        Rust (``jobs`` threads, default all cores); one row per run in the grid's order, as
        ``airloop sweep``. A run that failed has NaN indicators and its error in ``note``.
        Ctrl-C stops it (the runs under way finish first).

        ``client``: a ``dask.distributed.Client``: the runs are spread over its workers (one
        task per run, the system pickled as its TOML); the table equals the local one."""
        ms = None if mechanisms is None else [str(m) for m in mechanisms]
        if client is not None:
            points = self._s.grid(
                None if p_high is None else list(p_high), None if dp is None else list(dp), ms, max_runs
            )
            futures = client.map(
                _run_point,
                [self] * len(points),
                points,
                p_low=p_low,
                duration=duration,
                events=events,
                pure=False,
            )
            return Table.from_rows([json.loads(r) for r in client.gather(futures)])
        rows = json.loads(
            self._s.sweep(
                None if p_high is None else list(p_high),
                None if dp is None else list(dp),
                ms,
                p_low,
                duration,
                events,
                jobs,
                max_runs,
            )
        )
        return Table.from_rows(rows)

    def cosim(self, controller: bool = False, mechanism: Optional[str] = None, **kw: Any) -> "Cosim":
        """A co-simulation handle; see ``Cosim``."""
        return Cosim(self, controller=controller, mechanism=mechanism, **kw)


class Cosim:
    """The plant stepped from Python (``airloop_engine::Cosim``).

    ``controller=False`` (plant only): valve and pump commands come from you
    (``set_valve``, ``set_pump``, ``set_commands``) and act from the current time on.
    ``controller=True``: airloop's controller for ``mechanism`` runs inside at the system's
    sample rate. ``step_to(t)`` advances to a communication time (s); ``pressures()`` are
    absolute Pa, indexed as ``node_names``. The handle stops at ``duration`` (default the
    system's). Steps of any lengths give the same trajectory as one long run.

    Example::

        cs = airloop.load("double_bellows").cosim(duration="10 s")
        cs.set_pump(True)
        for i in range(1, 1001):
            p = cs.pressures()
            cs.set_valve(0, p[1] < cs.p_atm_pa + 50e3)
            cs.step_to(i * 1e-2)
    """

    def __init__(
        self,
        system: System,
        controller: bool = False,
        mechanism: Optional[str] = None,
        *,
        p_high: Optional[Quantity] = None,
        p_low: Optional[Quantity] = None,
        dp: Optional[Quantity] = None,
        duration: Optional[Quantity] = None,
    ):
        self.system = system
        self.p_atm_pa = system.p_atm_pa
        self._c = _core.Cosim(system._s, controller, mechanism, p_high, p_low, dp, duration)

    def __getattr__(self, name: str) -> Any:
        return getattr(self.__dict__["_c"], name)

    def pressures_gauge_kpa(self) -> np.ndarray:
        return (np.asarray(self._c.pressures()) - self.p_atm_pa) / 1e3


def _run_point(system: "System", point, p_low=None, duration=None, events=False) -> str:
    """One run of a sweep's grid, on a worker: the row as the contract's JSON text."""
    mechanism, p_high_pa, dp_pa = point
    r = system._s.run(mechanism, p_high_pa, p_low, dp_pa, duration, events, False)
    return r.row_json()


# -- measured logs ---------------------------------------------------------------------------


def analyze(
    log: Any,
    *,
    valve_power: Optional[float] = None,
    pump_power: Optional[float] = None,
    window: Optional[float] = None,
) -> Dict[str, Any]:
    """The paper's indicators from a measured log, as ``airloop analyze --json``: ``log`` is a
    path to a CSV log or a ``pandas.DataFrame`` (or a dict of arrays) with the log's columns
    (``t_s``, ``p_tank_kpa``, ``p_<chamber>_kpa``, ``valve_<name>``, ``pump``,
    ``pump_power_w``; see ``airloop analyze --help``). ``valve_power`` (W per energized
    valve), ``pump_power`` (W while ``pump`` is 1), ``window`` (s) as the CLI's flags.
    Returns the row as a dict (f, p_tank gauge kPa, P, e, cycles, the window, ``note``)."""
    if isinstance(log, (str, os.PathLike)):
        text = _core.analyze_path(os.fspath(log), valve_power, pump_power, window)
    else:
        cols = {str(k): log[k] for k in (log.columns if hasattr(log, "columns") else log.keys())}
        names = list(cols)
        data = [np.ascontiguousarray(np.asarray(cols[n], dtype=np.float64)).tobytes() for n in names]
        text = _core.analyze_columns(names, data, valve_power, pump_power, window)
    row = json.loads(text)
    return {k: (np.nan if v is None and k != "note" else v) for k, v in row.items()}


# -- module-level shortcuts ------------------------------------------------------------------


def load(path_or_name: str) -> System:
    """An embedded system by name (``embedded()``) or a system file by path."""
    return System.load(path_or_name)


def from_toml(text: str, label: str = "<string>") -> System:
    return System.from_toml(text, label)


def from_dict(d: Mapping[str, Any], label: str = "<dict>") -> System:
    return System.from_dict(d, label)


def _system(s: Union[System, str]) -> System:
    return s if isinstance(s, System) else System.load(s)


def run(system: Union[System, str], mechanism: Optional[str] = None, **kw: Any) -> Run:
    """``System.run`` on a system or a system's name/path."""
    return _system(system).run(mechanism, **kw)


def compare(system: Union[System, str] = "double_bellows", mechanisms: Optional[Iterable[str]] = None, **kw: Any) -> Comparison:
    return _system(system).compare(mechanisms, **kw)


def sweep(system: Union[System, str], **kw: Any) -> Table:
    return _system(system).sweep(**kw)
