"""airloop: the air supply of multi-chamber soft pneumatic actuators, from Python.

The engine is airloop's Rust one (``airloop._core``); this package gives it Python shapes:
systems you load and edit (``System``), runs whose indicators are attributes (``Run``),
traces as numpy arrays (``Trace``), tables for pandas / polars / pyarrow (``Table``), the
bench-log fits and the calibration with uncertainties (``fit_pump``, ``fit_flow``,
``fit_valve``, ``calibrate`` → ``FitResult``), a co-simulation handle (``Cosim``) and a
gymnasium environment (``airloop.gym``).

Units: inputs take a string with a unit as in a system file (``"75 kPa"``, ``"0.2 s"``,
``"1 L"``) or a plain number in SI (pressures are then gauge Pa, as in the file's text).
Result rows follow the CLI's JSON contract (pressures gauge kPa, f in Hz, P in W, e in
mWh/cycle); traces and fitted parameters are SI with absolute pressure (Pa), ``Trace.p_gauge_kpa``
for plots. Bad input raises ``ConfigError`` (a ``ValueError``) naming the field; Ctrl-C
stops any run, comparison, sweep or calibration.

>>> import airloop
>>> s = airloop.load("double_bellows")
>>> s.set("p_high", "80 kPa").get("controller.p_high")   # validated as in a system file
'80 kPa'
>>> r = s.run("iear", duration="30 s", trace=True)
>>> print(f"f = {r.frequency_hz:.2f} Hz, e = {r.energy_mwh_per_cycle:.1f} mWh/cycle")  # doctest: +ELLIPSIS
f = ... Hz, e = ... mWh/cycle
>>> r.trace.p_abs_pa.shape                                # 1 kHz × (tank, c1, c2), Pa
(30001, 3)
>>> table = s.sweep(p_high=["50 kPa", "75 kPa"], dp=["5 kPa"], duration="20 s")
>>> len(table), table["frequency_hz"].dtype               # DIDO and IEAR at 2 p_high
(4, dtype('float64'))
"""

from __future__ import annotations

import json
import os
from typing import Any, Dict, Iterable, List, Mapping, NamedTuple, Optional, Sequence, Tuple, Union

import numpy as np

from . import _core
from ._core import ConfigError, SimulationError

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
    "fit_pump",
    "fit_flow",
    "fit_valve",
    "calibrate",
    "FitResult",
    "ModelFit",
    "Param",
    "ROW_FIELDS",
]

__version__ = _core.__version__

Quantity = Union[str, float, int]

#: The fields of a result row: the CLI's ``--json`` contract (lab's ``ResultRow::FIELDS``), in order.
ROW_FIELDS = tuple(_core.row_fields())

_STR_FIELDS = {"mechanism", "note"}
_BOOL_FIELDS = {"steady"}
_INT_FIELDS = {"cycles"}


class Table:
    """Columns of equal length: numpy arrays (float, bool, int) or object arrays of str, in
    the units their names say (``frequency_hz`` Hz, ``p_high_kpa`` gauge kPa, …).

    ``table["frequency_hz"]`` is a column, ``len(table)`` the number of rows,
    ``table.rows()`` a list of dicts. ``to_pandas()``, ``to_polars()`` and the Arrow
    PyCapsule stream (``__arrow_c_stream__``, needs pyarrow) hand it to those libraries.

    >>> t = airloop.Table({"p_high_kpa": np.array([50.0, 75.0]), "steady": np.array([True, False])})
    >>> len(t), t.columns, t.rows()[1]
    (2, ['p_high_kpa', 'steady'], {'p_high_kpa': 75.0, 'steady': False})
    """

    def __init__(self, columns: Mapping[str, np.ndarray]):
        self._cols: Dict[str, np.ndarray] = dict(columns)
        lengths = {len(c) for c in self._cols.values()}
        if len(lengths) > 1:
            raise ValueError(f"columns of different lengths: {sorted(lengths)}")

    @classmethod
    def from_rows(cls, rows: Sequence[Mapping[str, Any]], fields: Sequence[str] = ROW_FIELDS) -> "Table":
        """A table of result rows (dicts of the JSON contract; None becomes NaN).

        >>> airloop.Table.from_rows([{"mechanism": "dido", "frequency_hz": 0.6}], ["mechanism", "frequency_hz"]).rows()
        [{'mechanism': 'dido', 'frequency_hz': 0.6}]
        """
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
        """The rows as dicts of Python scalars."""
        return [{k: _py(v[i]) for k, v in self._cols.items()} for i in range(len(self))]

    def to_dict(self) -> Dict[str, np.ndarray]:
        """Name → numpy column."""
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

    Arrays (n samples): ``t_s`` (s); ``p_abs_pa`` (Pa, n × nodes), ``volume_m3`` (m³,
    n × nodes), ``theta_rad`` (rad, n × actuators), ``gamma`` (open degree Γ, 0…1,
    n × valves), ``command`` (bool, n × valves), ``pump_on`` (bool), ``pump_power_w``,
    ``valve_power_w``, ``power_w`` (their sum; W), ``flow_kg_s`` (kg/s, n × passages,
    signed). The names of the columns: ``node_names``, ``valve_names``, ``actuator_names``,
    ``passage_names``. Each array is one copy of the engine's samples (no Python object per
    sample), made at first access.

    >>> tr = airloop.load("double_bellows").run("dido", duration="10 s", trace=True).trace
    >>> len(tr), tr.node_names, float(tr.t_s[-1])
    (10001, ['tank', 'c1', 'c2'], 10.0)
    >>> float(tr.p_gauge_kpa[:, 1].max()) > 60               # chamber c1 reached p_high, kPa
    True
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
        """Absolute pressure of one node, Pa.

        >>> float(airloop.load("double_bellows").run("dido", duration="1 s", trace=True).trace.pressure("tank")[0])
        226325.0
        """
        return self.p_abs_pa[:, self.node_names.index(node)]

    def columns(self) -> Dict[str, np.ndarray]:
        """Named 1-D columns, the measured-log names of ``airloop analyze`` where they exist
        (``p_<node>_kpa`` gauge kPa, ``volume_<node>_m3``, ``theta_<actuator>_rad``,
        ``valve_<name>`` bool, ``gamma_<name>``, ``flow_<passage>_kg_s``, ``pump``,
        ``pump_power_w`` and ``valves_power_w`` W, as ``airloop run --trace`` names them).

        >>> list(airloop.load("double_bellows").run("dido", duration="1 s", trace=True).trace.columns())[:4]
        ['t_s', 'p_tank_kpa', 'p_c1_kpa', 'p_c2_kpa']
        """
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
        # `valves_power_w` as in `airloop run --trace` (cli trace_file.rs): a `valve_…` column
        # is a valve's command to the log readers, so `analyze(trace.to_pandas())` works.
        cols["valves_power_w"] = self.valve_power_w
        return cols

    def table(self) -> Table:
        """``columns()`` as a ``Table``."""
        return Table(self.columns())

    def to_pandas(self):
        """A ``pandas.DataFrame`` with one column per signal (pressures gauge kPa)."""
        return self.table().to_pandas()

    def to_polars(self):
        """A ``polars.DataFrame`` with one column per signal (polars must be installed)."""
        return self.table().to_polars()

    def __arrow_c_stream__(self, requested_schema=None):
        """The Arrow PyCapsule stream of ``table()`` (through pyarrow)."""
        return self.table().__arrow_c_stream__(requested_schema)

    def __repr__(self) -> str:
        return f"Trace({len(self)} samples, {self.t_s[0] if len(self) else 0:.3f}..{self.t_s[-1] if len(self) else 0:.3f} s)"


class Run:
    """The result of one run. The JSON contract's fields are attributes (``frequency_hz`` Hz,
    ``tank_pressure_kpa`` gauge kPa, ``power_w`` W, ``energy_mwh_per_cycle`` mWh, …, see
    ``ROW_FIELDS``; NaN where the run gave no number, and then ``note`` says why); ``row`` is
    that dict, ``table()`` a one-row ``Table``, ``trace`` the samples (when run with
    ``trace=True``, else None).

    >>> r = airloop.load("double_bellows").run("dido")
    >>> r.mechanism, r.steady, round(r.frequency_hz, 2)       # Hz
    ('dido', True, 0.49)
    >>> r.row["power_w"] == r.power_w                          # W
    True
    """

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
        """The row exactly as ``airloop run --json`` prints it (null for NaN; every field of
        the contract, ``ROW_FIELDS`` and the gait and exergy extras).

        >>> airloop.load("double_bellows").run("dido", duration="20 s").json_row()["mechanism"]
        'dido'
        """
        return json.loads(self._native.row_json())

    @property
    def trace(self) -> Optional[Trace]:
        """The samples (``Trace``) of a run made with ``trace=True``, else None."""
        if self._trace is None:
            names = self._native.trace_names()
            if names is not None:
                self._trace = Trace(self._native, names, self._p_atm_pa)
        return self._trace

    def table(self) -> Table:
        """The indicators as a one-row ``Table`` (the contract's units)."""
        return Table.from_rows([self.row])

    def to_pandas(self):
        """The indicators as a one-row ``pandas.DataFrame``."""
        return self.table().to_pandas()

    def mass_account(self) -> Dict[str, Any]:
        """Air held, exchanged and pumped over the run, kg, and the imbalance.

        >>> m = airloop.load("double_bellows").run("dido", duration="20 s").mass_account()
        >>> abs(m["relative_imbalance"]) < 1e-5                # the integrator's mass error
        True
        """
        return self._native.mass_account()

    def energy(self) -> Dict[str, Any]:
        """Electric energy of the run, J (``valve_energy_j``, ``pump_energy_j``), and the time
        the pump and each valve were on, s (``pump_on_s``, ``valve_on_s``).

        >>> e = airloop.load("double_bellows").run("dido", duration="20 s").energy()
        >>> e["pump_energy_j"] > 0
        True
        """
        return self._native.energy()

    @property
    def cycle_ends_s(self) -> np.ndarray:
        """Times at which actuation cycles ended, s."""
        return np.asarray(self._native.cycle_ends_s())

    def __repr__(self) -> str:
        r = self.row
        return (
            f"Run({r['mechanism']}: f = {r['frequency_hz']:.3f} Hz, e = {r['energy_mwh_per_cycle']:.2f} mWh/cycle, "
            f"P = {r['power_w']:.2f} W, steady = {r['steady']})"
        )


class Comparison:
    """Runs of several mechanisms at one working point: ``runs`` by mechanism, ``table()``,
    ``to_pandas()``; ``str()`` is the CLI's compare table (f in Hz, p_tank gauge kPa, P in W,
    e in mWh/cycle, Δ against DIDO).

    >>> c = airloop.load("double_bellows").compare(duration="30 s")
    >>> list(c.runs), c["iear"].energy_mwh_per_cycle < c["dido"].energy_mwh_per_cycle
    (['dido', 'iear'], True)
    >>> print(str(c).splitlines()[0])  # doctest: +NORMALIZE_WHITESPACE
    mechanism f (Hz) Δf p_tank (kPa) P (W) ΔP e (mWh/cycle) Δe steady
    """

    def __init__(self, runs: List[Run]):
        self.runs: Dict[str, Run] = {r.mechanism: r for r in runs}

    def __getitem__(self, mechanism: str) -> Run:
        return self.runs[mechanism]

    def table(self) -> Table:
        """One row per mechanism (the contract's units)."""
        return Table.from_rows([r.row for r in self.runs.values()])

    def to_pandas(self):
        """``table()`` as a ``pandas.DataFrame``."""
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
    validated as the file would be, and raises ``ConfigError`` (nothing changes) if bad.

    Facts: ``name``, ``description``, ``nodes``, ``valves``, ``passages``, ``chambers``,
    ``tank``, ``mechanisms`` (those the layout supports), ``default_mechanism``,
    ``p_atm_pa`` (Pa), ``duration_s`` (s). Work: ``run``, ``compare``, ``sweep``,
    ``calibrate``, ``cosim``.

    >>> s = airloop.load("double_bellows")
    >>> s.nodes, s.mechanisms, s.duration_s
    (['tank', 'c1', 'c2'], ['dido', 'iear'], 60.0)
    >>> s.set("tank.volume", "2 L").get("node.tank.volume")
    '2 L'
    """

    def __init__(self, native: "_core.System"):
        self._s = native

    # -- loading -------------------------------------------------------------------------
    @classmethod
    def load(cls, path_or_name: str) -> "System":
        """An embedded system (``airloop.embedded()``) or a system file (TOML).

        >>> airloop.System.load("double_bellows").name
        'double_bellows'
        """
        return cls(_core.System.load(str(path_or_name)))

    @classmethod
    def from_toml(cls, text: str, label: str = "<string>") -> "System":
        """A system from the text of a system file; ``label`` names it in error messages.

        >>> s = airloop.load("double_bellows")
        >>> airloop.System.from_toml(s.to_toml()).to_dict() == s.to_dict()
        True
        """
        return cls(_core.System.from_toml(text, label))

    @classmethod
    def from_dict(cls, d: Mapping[str, Any], label: str = "<dict>") -> "System":
        """A system from a dict of the system-file schema (what ``to_dict`` gives).

        >>> d = airloop.load("double_bellows").to_dict()
        >>> airloop.System.from_dict(d).nodes
        ['tank', 'c1', 'c2']
        """
        return cls(_core.System.from_json(json.dumps(d), label))

    def to_dict(self) -> Dict[str, Any]:
        """The resolved system (SI numbers, every default filled in) as a dict of the file
        schema.

        >>> sorted(airloop.load("double_bellows").to_dict())[:3]
        ['actuator', 'air', 'chamber']
        """
        return json.loads(self._s.resolved_json())

    def to_toml(self) -> str:
        """The system file with the edits made by ``set``, as TOML text (units as written).

        >>> "p_high" in airloop.load("double_bellows").set("p_high", "70 kPa").to_toml()
        True
        """
        return self._s.toml()

    def resolved_toml(self) -> str:
        """``to_dict()`` as TOML text: SI numbers, every default filled in."""
        return self._s.resolved_toml()

    def copy(self) -> "System":
        """An independent copy (edits of one leave the other alone).

        >>> a = airloop.load("double_bellows"); b = a.copy().set("p_high", "90 kPa")
        >>> a.get("p_high") != b.get("p_high")
        True
        """
        return System(_core.System.from_toml(self._s.toml(), self.name))

    def __getstate__(self):
        return {"toml": self._s.toml()}

    def __setstate__(self, state):
        self._s = _core.System.from_toml(state["toml"], "<pickle>")

    # -- parameters ----------------------------------------------------------------------
    def get(self, path: str) -> Any:
        """The value at ``path`` in the file, as written there (a quantity keeps its unit), or
        None if the file leaves it out. Paths as ``set`` takes them, short forms included.

        >>> s = airloop.load("double_bellows")
        >>> s.get("controller.p_high"), s.get("p_high"), s.get("solenoid.tau_on")
        ('75 kPa', '75 kPa', '0.2 s')
        """
        j = self._s.get_json(path)
        return None if j is None else json.loads(j)

    def set(self, path: str, value: Union[Quantity, bool]) -> "System":
        """Sets a parameter, with the system file's validation and messages
        (``airloop_config::edit``, shared with the playground and the studies' ``--vary``).

        ``path``: ``controller.p_high``, ``valve_type.solenoid.tau_on``, ``node.tank.volume``;
        arrays of tables take an entry's name or index (``passage.inlet1``, ``node[0]``); a
        short form whose first segment is found in one place only works too: ``p_high``
        (``[controller]``), ``tank.volume`` (the ``[[node]]`` named tank), ``solenoid.tau_on``
        (a ``[valve_type]``). ``value``: text with a unit (``"75 kPa"``, ``"0.1 s"``,
        ``"2 L"``) or a number in SI (pressures gauge Pa, times s, volumes m³). Bad input
        raises ``ConfigError`` and changes nothing. Returns the system, for chaining.

        >>> s = airloop.load("double_bellows")
        >>> s.set("p_high", "80 kPa").set("solenoid.tau_on", 0.1).get("valve_type.solenoid.tau_on")
        '0.1 s'
        >>> s.set("tank.volume", "-1 L")
        Traceback (most recent call last):
        ...
        airloop.ConfigError: ...
        """
        self._s.set(path, value)
        return self

    def update(self, values: Mapping[str, Union[Quantity, bool]]) -> "System":
        """``set`` for each ``path: value`` of a mapping, in order.

        >>> airloop.load("double_bellows").update({"p_high": "80 kPa", "dp": "5 kPa"}).get("dp")
        '5 kPa'
        """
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

        ``mechanism``: ``"dido"``, ``"iear"``, … (default the system's own). ``p_high``,
        ``p_low``: thresholds (``"75 kPa"`` or gauge Pa); ``dp``: IEAR's Δp (``"10 kPa"`` or
        Pa); ``duration``: simulated time (``"60 s"`` or s); ``events``: act at the exact
        threshold crossings instead of sampling; ``trace``: keep every sample
        (``Run.trace``). The interpreter lock is released while it simulates; Ctrl-C stops it.

        >>> r = airloop.load("double_bellows").run("iear", dp="10 kPa", duration="30 s")
        >>> r.mechanism, r.dp_kpa
        ('iear', 10.0)
        """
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
        """Each mechanism (default: all the layout supports) at one working point, in parallel
        (arguments as ``run``); a ``Comparison``. Ctrl-C stops it.

        >>> c = airloop.load("double_bellows").compare(["dido"], p_high="70 kPa", duration="20 s")
        >>> c["dido"].p_high_kpa
        70.0
        """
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
        row: str = "full",
        client: Any = None,
    ) -> Table:
        """Every mechanism × p_high × Δp (Δp only for recirculating mechanisms), in parallel in
        Rust (``jobs`` threads, default all cores); one row per run in the grid's order, as
        ``airloop sweep``. A run that failed has NaN indicators and its error in ``note``.
        Ctrl-C stops it (the runs under way finish first).

        ``p_high``, ``dp``: lists of quantities (``"75 kPa"`` or gauge Pa); ``max_runs``
        bounds the grid before anything runs. ``row``: ``"full"``, every field, or ``"core"``,
        the paper's indicators, strokes and walk at under half the cost per run (the exergy
        and Figure S1 fields are then NaN), as ``airloop sweep --row``. ``client``: a
        ``dask.distributed.Client``: the runs are spread over its workers (one task per run,
        the system pickled as its TOML); the table equals the local one.

        >>> t = airloop.load("double_bellows").sweep(p_high=["60 kPa", "80 kPa"], mechanisms=["dido"], duration="20 s")
        >>> t["p_high_kpa"].tolist(), t["mechanism"].tolist()
        ([60.0, 80.0], ['dido', 'dido'])
        """
        ms = None if mechanisms is None else [str(m) for m in mechanisms]
        if client is not None:
            # A bad row is refused here, not on every worker after the tasks are sent.
            row = _core.row_content(str(row))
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
                row=row,
                pure=False,
            )
            return Table.from_rows(client.gather(futures))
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
                row,
            )
        )
        return Table.from_rows(rows)

    def calibrate(self, log: Any, free: Union[str, Sequence[str]], **kw: Any) -> "FitResult":
        """``airloop.calibrate(self, log, free, ...)``: fit parameters of this system to a
        measured trace (see there).

        >>> s = airloop.load("double_bellows")
        >>> m = s.run("dido", duration="2 s", events=True, trace=True).trace.to_pandas()
        >>> fit = s.calibrate(m[["t_s", "p_tank_kpa", "p_c1_kpa"]], "pump_free_flow", mechanism="dido")
        >>> fit.params["pump_free_flow"].unit                   # SI: the mass flow
        'kg/s'
        """
        return calibrate(self, log, free, **kw)

    def cosim(self, controller: bool = False, mechanism: Optional[str] = None, **kw: Any) -> "Cosim":
        """A co-simulation handle; see ``Cosim``.

        >>> cs = airloop.load("double_bellows").cosim(duration="1 s")
        >>> cs.step_to(0.5); round(cs.time, 3)                   # s
        0.5
        """
        return Cosim(self, controller=controller, mechanism=mechanism, **kw)


class Cosim:
    """The plant stepped from Python (``airloop_engine::Cosim``).

    ``controller=False`` (plant only): valve and pump commands come from you
    (``set_valve``, ``set_pump``, ``set_commands``) and act from the current time on.
    ``controller=True``: airloop's controller for ``mechanism`` runs inside at the system's
    sample rate. ``step_to(t)`` advances to a communication time (s); ``pressures()`` are
    absolute Pa, indexed as ``node_names``. The handle stops at ``duration`` (default the
    system's). Steps of any lengths give the same trajectory as one long run.

    Methods: ``step_to(t_s)``, ``step(h_s)``, ``reset()``; commands ``set_valve(i, on)``,
    ``set_pump(on)``, ``set_commands(valves, pump=None)``; state ``pressures()`` (Pa abs),
    ``volumes()`` (m³), ``bending_angles()`` (rad), ``open_degrees()`` (Γ),
    ``passage_flows()`` (kg/s), ``commands()``, ``energy()`` (J), ``mass_account()`` (kg);
    attributes ``time``, ``stop_time`` (s), ``pump_on``, ``pump_power_w``,
    ``valve_power_w`` (W), ``cycles``, ``node_names``, ``valve_names``.

    Commands from Python: open inlet1 (valve 0) for 1 s, then close it; chamber c1 fills
    from the tank and then holds its air:

    >>> cs = airloop.load("double_bellows").cosim(duration="10 s")
    >>> cs.valve_names[0], cs.node_names
    ('inlet1', ['tank', 'c1', 'c2'])
    >>> cs.set_valve(0, True); cs.step_to(1.0)
    >>> cs.set_valve(0, False); cs.step_to(2.0)
    >>> p1 = cs.pressures_gauge_kpa()[1]; cs.step_to(3.0)
    >>> bool(p1 > 10 and abs(cs.pressures_gauge_kpa()[1] - p1) < 1e-6)   # kPa: filled, then held
    True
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
        """``pressures()`` gauge, kPa."""
        return (np.asarray(self._c.pressures()) - self.p_atm_pa) / 1e3


def _run_point(system: "System", point, p_low=None, duration=None, events=False, row="full") -> Dict[str, Any]:
    """One run of a sweep's grid, on a worker: the row the local sweep gives for it (a sweep
    of this one point, so a failed run is a row with its error in ``note`` there too)."""
    mechanism, p_high_pa, dp_pa = point
    (r,) = json.loads(system._s.sweep([p_high_pa], [dp_pa], [mechanism], p_low, duration, events, None, 1, row))
    return r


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
    (``t_s`` s, ``p_tank_kpa`` and ``p_<chamber>_kpa`` gauge kPa, ``valve_<name>`` and
    ``pump`` 0/1, ``pump_power_w`` W; see ``airloop analyze --help``). ``valve_power`` (W per
    energized valve), ``pump_power`` (W while ``pump`` is 1), ``window`` (s) as the CLI's
    flags. Returns the row as a dict (``frequency_hz`` Hz, ``tank_pressure_kpa`` gauge kPa,
    ``power_w`` W, ``energy_mwh_per_cycle`` mWh, ``cycles``, the window, ``note``).

    A simulated run's trace analysed as if measured gives the run's own f:

    >>> r = airloop.load("double_bellows").run("dido", duration="40 s", trace=True)
    >>> row = airloop.analyze(r.trace.to_pandas())
    >>> abs(row["frequency_hz"] - r.frequency_hz) < 0.05 * r.frequency_hz   # Hz
    True
    """
    if isinstance(log, (str, os.PathLike)):
        text = _core.analyze_path(os.fspath(log), valve_power, pump_power, window)
    else:
        cols = {str(k): log[k] for k in (log.columns if hasattr(log, "columns") else log.keys())}
        names = list(cols)
        data = [np.ascontiguousarray(np.asarray(cols[n], dtype=np.float64)).tobytes() for n in names]
        text = _core.analyze_columns(names, data, valve_power, pump_power, window)
    row = json.loads(text)
    return {k: (np.nan if v is None and k != "note" else v) for k, v in row.items()}


# -- fits and calibration --------------------------------------------------------------------


class Param(NamedTuple):
    """A fitted parameter: ``value`` and its standard uncertainty ``sigma``, both in ``unit``
    (SI; pressures absolute). Unpacks as ``value, sigma, unit = p``.

    >>> p = airloop.Param(2.5e-5, 1e-7, "kg/s")
    >>> f"{p.value:.2e} ± {p.sigma:.0e} {p.unit}"
    '2.50e-05 ± 1e-07 kg/s'
    """

    value: float
    sigma: float
    unit: str


class ModelFit:
    """One fitted model: ``params`` (name → ``Param``, SI), ``covariance`` (k × k numpy
    array in the parameters' order and SI units), ``quality`` (``r_squared``, ``rms`` in the
    fitted quantity's unit, ``n_samples``) and ``correlation_factor`` (the batch-means factor
    ≥ 1 by which correlated residuals widened the white-noise covariance).

    >>> fit = airloop.fit_pump(_example_pump_log(), tank_volume="1 L")
    >>> sorted(fit.models["linear"].params)
    ['free_flow', 'zero_at']
    """

    def __init__(self, name: str, raw: Mapping[str, Any]):
        self.name = name
        self.params: Dict[str, Param] = {
            q["name"]: Param(_num(q["value"]), _num(q["std_uncertainty"]), q["unit"]) for q in raw["params"]
        }
        k = len(self.params)
        self.covariance: np.ndarray = np.array([_num(x) for x in raw["covariance"]], dtype=float).reshape(k, k)
        self.quality: Dict[str, Any] = {key: (_num(v) if key != "n_samples" else v) for key, v in raw["quality"].items()}
        self.correlation_factor: float = _num(raw["correlation_factor"])
        self._raw = raw

    def __repr__(self) -> str:
        ps = ", ".join(f"{n} = {p.value:.6g} ± {p.sigma:.2g} {p.unit}" for n, p in self.params.items())
        return f"ModelFit({self.name}: {ps})"


def _num(v: Any) -> float:
    return np.nan if v is None else float(v)


class FitResult:
    """What a fit (``fit_pump``, ``fit_flow``, ``fit_valve``) or ``calibrate`` returns.

    ``params`` (name → ``Param(value, sigma, unit)``, SI, pressures absolute) and
    ``covariance`` are those of the main model (the linear pump curve, or the polynomial with
    ``curve="polynomial"``; ISO 6358 for a flow fit when fitted; the timing of a valve; the
    calibrated parameters); ``models`` holds every fitted model; ``toml`` is the snippet for
    the system file, as ``airloop fit ... `` prints it; ``to_pandas()`` one row per parameter
    of every model; ``info`` the rest (pulse lengths, iterations, RMS, …).

    >>> fit = airloop.fit_pump(_example_pump_log(), tank_volume="1 L")
    >>> fit.toml.splitlines()[1]
    '[pump]'
    >>> list(fit.to_pandas().columns)
    ['model', 'name', 'value', 'sigma', 'unit']
    """

    def __init__(self, raw: Mapping[str, Any]):
        self.kind: str = raw["kind"]
        self.models: Dict[str, ModelFit] = {k: ModelFit(k, v) for k, v in raw["models"].items()}
        self.primary: str = raw["primary"]
        self.toml: str = raw["snippet"]
        self.info: Dict[str, Any] = {k: v for k, v in raw.items() if k not in ("models", "snippet", "kind", "primary")}

    @property
    def params(self) -> Dict[str, Param]:
        """The main model's parameters, name → ``Param(value, sigma, unit)`` (SI)."""
        return self.models[self.primary].params

    @property
    def covariance(self) -> np.ndarray:
        """The main model's covariance (k × k, SI, in the order of ``params``)."""
        return self.models[self.primary].covariance

    @property
    def quality(self) -> Dict[str, Any]:
        """The main model's ``r_squared``, ``rms`` and ``n_samples``."""
        return self.models[self.primary].quality

    def table(self) -> Table:
        """One row per parameter of every model: model, name, value, sigma, unit (SI)."""
        rows = [
            {"model": m, "name": n, "value": p.value, "sigma": p.sigma, "unit": p.unit}
            for m, f in self.models.items()
            for n, p in f.params.items()
        ]
        cols = {k: np.array([r[k] for r in rows], dtype=object if k in ("model", "name", "unit") else float) for k in ("model", "name", "value", "sigma", "unit")}
        return Table(cols)

    def to_pandas(self):
        """``table()`` as a ``pandas.DataFrame``."""
        return self.table().to_pandas()

    def __repr__(self) -> str:
        return f"FitResult({self.kind}: {self.models[self.primary]!r})"


def _column(v: Any) -> np.ndarray:
    """A column as contiguous float64, without a Python object per value where it is numeric
    already; text that is not a number becomes NaN, which the reader then reports by row."""
    try:
        a = np.asarray(v, dtype=np.float64)
    except (TypeError, ValueError):
        raw = np.asarray(v, dtype=object)
        a = np.array([_to_float(x) for x in raw], dtype=np.float64)
    return np.ascontiguousarray(a.reshape(-1))


def _to_float(x: Any) -> float:
    try:
        return float(x)
    except (TypeError, ValueError):
        return np.nan


def _table_columns(log: Any) -> Tuple[List[str], List[Any]]:
    """Names and columns of a pandas / polars DataFrame, a pyarrow Table, a dict of arrays,
    or any object with the Arrow PyCapsule stream (``__arrow_c_stream__``, through pyarrow)."""
    if isinstance(log, Mapping):
        names = [str(k) for k in log.keys()]
        return names, [log[k] for k in log.keys()]
    if hasattr(log, "column_names"):  # pyarrow.Table
        return list(log.column_names), [log[n] for n in log.column_names]
    if hasattr(log, "columns") and hasattr(log, "__getitem__"):  # pandas, polars
        names = [str(c) for c in log.columns]
        return names, [log[c] for c in log.columns]
    if hasattr(log, "__arrow_c_stream__"):
        import pyarrow as pa

        t = pa.table(log)
        return list(t.column_names), [t[n] for n in t.column_names]
    raise TypeError(
        f"a log is a path to a CSV file, a DataFrame (pandas, polars), a pyarrow Table or a dict of arrays; got {type(log).__name__}"
    )


def _log_args(log: Any, tests: bool = True) -> "_core.LogArgs":
    """The native fits' ``log`` argument: (path, names, columns, test codes, test labels)."""
    if isinstance(log, (str, os.PathLike)):
        return os.fspath(log), None, None, None, None
    names, cols = _table_columns(log)
    codes = labels = None
    keep_names: List[str] = []
    data: List[bytes] = []
    for n, c in zip(names, cols):
        if tests and n.strip().lower() == "test":
            codes, labels = _codes(c)
            continue
        keep_names.append(n)
        data.append(_column(c).tobytes())
    return None, keep_names, data, codes, labels


def _codes(column: Any) -> Tuple[bytes, List[str]]:
    """A label column as int64 codes (−1 for a missing label) and the labels as text."""
    try:
        import pandas as pd

        codes, uniques = pd.factorize(pd.Series(np.asarray(column, dtype=object)))
        labels = [str(u) for u in uniques]
    except ImportError:
        raw = np.asarray(column, dtype=object).astype(str)
        uniques, codes = np.unique(raw, return_inverse=True)
        labels = [str(u) for u in uniques]
    return np.ascontiguousarray(np.asarray(codes, dtype=np.int64)).tobytes(), labels


def fit_pump(
    log: Any,
    *,
    tank_volume: Quantity,
    power: bool = False,
    degree: int = 3,
    curve: str = "linear",
    max_log_bytes: int = 128 << 20,
) -> FitResult:
    """The pump curve from a tank-inflation log (S35, S36), as ``airloop fit pump``.

    ``log``: a path to the CSV log, or a DataFrame (pandas, polars, pyarrow, or a dict of
    arrays) with columns ``t_s`` (s) and ``p_tank_kpa`` (gauge kPa), optionally ``power_w``
    (W). ``tank_volume``: the rigid tank the pump fills (``"1 L"``, or m³). ``power``: also fit
    the power curve. ``degree``: of the polynomial curves. ``curve``: ``"linear"`` or
    ``"polynomial"``, the form in ``toml``.

    Returns a ``FitResult``: ``params`` of the linear curve ``free_flow`` (kg/s) and
    ``zero_at`` (Pa, absolute), each with its standard uncertainty; ``models``: ``linear``,
    ``polynomial`` (``coefficients[i]`` in kg/s against ``x = p_gauge/100 kPa``) and, with
    ``power``, ``power_linear`` (``at_ambient`` W, ``slope`` W/Pa) and ``power_polynomial``.
    A bad column, NaN, unsorted time or a gap raises ``ConfigError`` naming column and row.

    >>> fit = airloop.fit_pump(_example_pump_log(), tank_volume="1 L")
    >>> q, sigma, unit = fit.params["free_flow"]
    >>> print(f"{q * 60e3 / _RHO_N:.2f} L/min ANR, σ/Q = {sigma / q:.0e}")  # doctest: +ELLIPSIS
    3.00 L/min ANR, σ/Q = ...
    >>> print(fit.toml.splitlines()[2])  # doctest: +ELLIPSIS
    flow = { kind = "linear", free_flow = "3.00... L/min", zero_at = "... kPa" }
    """
    return FitResult(
        json.loads(
            _core.fit_pump(_log_args(log, tests=False), tank_volume, int(degree), bool(power), str(curve), int(max_log_bytes))
        )
    )


def fit_flow(
    log: Any,
    *,
    upstream_volume: Quantity,
    model: str = "both",
    free_m: bool = False,
    name: str = "valve",
    max_log_bytes: int = 128 << 20,
) -> FitResult:
    """The flow function Ψ(p_high, p_low) from two-tank tests (S37, S38), as ``airloop fit flow``.

    ``log``: a path or a DataFrame with ``t_s`` (s), ``p_high_kpa``, ``p_low_kpa`` (gauge kPa)
    and optionally ``test`` (one label per test). ``upstream_volume``: the upstream tank
    (``"10 L"``, or m³). ``model``: ``"iso6358"``, ``"quartic"`` or ``"both"``; ``free_m``: fit
    ISO 6358's subsonic exponent too (else 0.5); ``name``: of the ``[flow_law.NAME]`` table.

    ``params`` are ISO 6358's ``C`` (m³/(s·Pa)), ``b`` (1) and with ``free_m`` ``m`` (1),
    with standard uncertainties; ``models["quartic"]`` the 15 S38 ``coefficients[i]`` (kg/s).

    >>> fit = airloop.fit_flow(_example_flow_log(), upstream_volume="1 L", model="iso6358")
    >>> c, sigma, unit = fit.params["C"]
    >>> print(f"C = {c / 1e-8:.3f} dm3/(s*bar), b = {fit.params['b'].value:.2f}")
    C = 0.150 dm3/(s*bar), b = 0.30
    """
    return FitResult(
        json.loads(
            _core.fit_flow(_log_args(log), upstream_volume, str(model), bool(free_m), str(name), int(max_log_bytes))
        )
    )


def fit_valve(
    log: Any,
    *,
    tank_volume: Quantity,
    c: Quantity,
    b: float,
    m: float = 0.5,
    pulse: Optional[Quantity] = None,
    name: str = "valve",
    max_log_bytes: int = 128 << 20,
) -> FitResult:
    """Valve switching times τ_ON, τ_OFF from pulse tests (S39–S41), as ``airloop fit valve``.

    ``log``: a path or a DataFrame with ``t_s`` (s, 0 = command ON), ``p_tank_kpa`` (gauge kPa),
    optionally ``p_other_kpa`` (the valve's other side; absent = the tank vents to atmosphere),
    ``pulse_s`` (s, constant per test) and ``test``. ``tank_volume``: m³ or ``"1 L"``; ``c``,
    ``b``, ``m``: the valve's ISO 6358 law (``c`` in m³/(s·Pa) or ``"0.15 dm3/(s*bar)"``);
    ``pulse``: the pulse length for a log without ``pulse_s`` (s or ``"50 ms"``).

    ``params``: ``tau_on``, ``tau_off`` (s) with standard uncertainties; ``toml`` the
    ``[valve.NAME]`` snippet; ``info["pulses_s"]`` the pulse lengths found.

    >>> fit = airloop.fit_valve(_example_pulse_log(tau_on=0.2, tau_off=0.15),
    ...                         tank_volume="1 L", c="0.15 dm3/(s*bar)", b=0.3)
    >>> print(f"τ_ON = {fit.params['tau_on'].value:.2f} s, τ_OFF = {fit.params['tau_off'].value:.2f} s")
    τ_ON = 0.20 s, τ_OFF = 0.15 s
    """
    return FitResult(
        json.loads(
            _core.fit_valve(_log_args(log), tank_volume, c, float(b), float(m), pulse, str(name), int(max_log_bytes))
        )
    )


def calibrate(
    system: Union["System", str],
    log: Any,
    free: Union[str, Sequence[str]],
    *,
    mechanism: Optional[str] = None,
    nodes: Optional[Sequence[str]] = None,
    start: Optional[Mapping[str, Quantity]] = None,
    every: int = 1,
    max_iterations: int = 30,
    max_samples: int = 10_000_000,
    max_log_bytes: int = 128 << 20,
    system_mode: bool = False,
) -> FitResult:
    """Fits parameters of ``system`` so that its simulated pressures match a measured trace
    (Levenberg–Marquardt), as ``airloop calibrate``.

    ``log``: a path or a DataFrame of a measured log as ``analyze`` reads it (``t_s`` in s from
    the system's initial state, ``p_tank_kpa`` and ``p_<node>_kpa`` gauge kPa; a run's
    ``trace.to_pandas()`` has these columns). ``free``: parameters to fit, ``"valve_c:PASSAGE"``,
    ``"pump_free_flow"``, ``"tank_volume:NODE"``, ``"valve_tau:VALVE"`` (a list, or one string
    comma-separated). ``start``: starting values instead of the system's, e.g.
    ``{"pump_free_flow": "2.2 L/min"}`` (numbers SI). ``nodes``: only these measured nodes.
    ``every``: use every N-th row. Ctrl-C stops it.

    ``params``: each free parameter, SI (kg/s, m³/(s·Pa), m³, s) with its standard uncertainty
    (σ²(JᵀJ)⁻¹: sensor noise, a model that fits); ``toml`` the lines for the system file;
    ``info``: ``rms_pa``, ``initial_rms_pa``, ``iterations``, ``converged``, ….

    >>> s = airloop.load("double_bellows")
    >>> trace = s.run("dido", duration="2 s", events=True, trace=True).trace.to_pandas()
    >>> measured = trace[["t_s", "p_tank_kpa", "p_c1_kpa", "p_c2_kpa"]]  # what a bench logs
    >>> fit = airloop.calibrate(s, measured, "pump_free_flow", mechanism="dido",
    ...                         start={"pump_free_flow": "2.2 L/min"})  # truth: 2.75 L/min
    >>> q = fit.params["pump_free_flow"]
    >>> print(f"{q.value * 60e3 / _RHO_N:.3f} L/min, converged: {fit.info['converged']}")
    2.750 L/min, converged: True
    """
    sys_ = _system(system)
    if isinstance(free, str):
        free = [f for f in free.split(",") if f.strip()]
    log_arg = _log_args(log, tests=False)
    st = None if start is None else {str(k): v for k, v in start.items()}
    return FitResult(
        json.loads(
            _core.calibrate_system(
                sys_._s,
                log_arg,
                [str(f) for f in free],
                mechanism,
                None if nodes is None else [str(n) for n in nodes],
                st,
                int(every),
                int(max_iterations),
                int(max_samples),
                int(max_log_bytes),
                bool(system_mode),
            )
        )
    )


# The docstrings' data: bench logs of known truth, the closed form or a fine integration of
# the model's own laws (docs/model.md §11). Constants as airloop_model::air.
_P_ATM_PA = 101_325.0
_R_S_T = 287.05 * 293.15  # R_s·T, J/kg
_RHO_N = _P_ATM_PA / _R_S_T  # kg/m³ at ANR


def _example_pump_log() -> Dict[str, np.ndarray]:
    """60 s at 1 kHz of a 1 L tank filled by a linear pump (3 L/min ANR free flow, zero at
    200 kPa gauge): the closed form p' = p'_zero·(1 − e^(−t/τ)) of S36 with 0.05 kPa of
    sensor noise (seed 7). Columns ``t_s`` (s) and ``p_tank_kpa`` (gauge kPa)."""
    q_free = 3.0 / 60e3 * _RHO_N  # kg/s
    tau = 200e3 * 1e-3 / (_R_S_T * q_free)  # s
    t = np.arange(60_000) * 1e-3
    p = 200.0 * (1.0 - np.exp(-t / tau)) + np.random.default_rng(7).normal(0.0, 0.05, t.size)
    return {"t_s": t, "p_tank_kpa": p}


def _iso6358(c: float, b: float, p_high: float, p_low: float) -> float:
    """ISO 6358 mass flow (m = 0.5), kg/s, absolute Pa."""
    r = p_low / p_high
    if r <= b:
        return c * _RHO_N * p_high
    return c * _RHO_N * p_high * max(0.0, 1.0 - ((r - b) / (1.0 - b)) ** 2) ** 0.5


def _vent(p0: float, p_out: float, volume: float, flow, n: int, h: float = 1e-3, sub: int = 10) -> np.ndarray:
    """A rigid tank at p0 (absolute Pa) venting into p_out through flow(t, p_tank, p_out)
    (kg/s), integrated by RK2 at h/sub and logged every h: n samples."""
    out = np.empty(n)
    p, t, dt = p0, 0.0, h / sub
    for i in range(n):
        out[i] = p
        for _ in range(sub):
            k1 = -flow(t, p, p_out) * _R_S_T / volume
            k2 = -flow(t + dt, p + dt * k1, p_out) * _R_S_T / volume
            p, t = p + 0.5 * dt * (k1 + k2), t + dt
    return out


def _example_flow_log() -> Dict[str, np.ndarray]:
    """Two-tank tests of a fully open valve, ISO 6358 C = 0.15 dm3/(s*bar), b = 0.3: a 1 L
    tank at 300 kPa venting into 0, 25, 50, 75 and 100 kPa (gauge) until within 2 kPa, 1 kHz.
    Columns ``test``, ``t_s`` (s), ``p_high_kpa``, ``p_low_kpa`` (gauge kPa)."""
    cols: Dict[str, List[np.ndarray]] = {"test": [], "t_s": [], "p_high_kpa": [], "p_low_kpa": []}
    for low in (0.0, 25.0, 50.0, 75.0, 100.0):
        pl = _P_ATM_PA + low * 1e3
        p = _vent(_P_ATM_PA + 300e3, pl, 1e-3, lambda t, ph, pl: _iso6358(0.15e-8, 0.3, ph, pl), 12_000, sub=2)
        p = p[p - pl > 2e3]
        cols["test"].append(np.full(p.size, f"low{low:g}", dtype=object))
        cols["t_s"].append(np.arange(p.size) * 1e-3)
        cols["p_high_kpa"].append((p - _P_ATM_PA) / 1e3)
        cols["p_low_kpa"].append(np.full(p.size, low))
    return {k: np.concatenate(v) for k, v in cols.items()}


def _example_pulse_log(tau_on: float = 0.2, tau_off: float = 0.15) -> Dict[str, np.ndarray]:
    """Pulse tests of a valve (ISO 6358 C = 0.15 dm3/(s*bar), b = 0.3; linear timing τ_ON,
    τ_OFF, S40/S41) venting a 1 L tank from 200 kPa: ON at 0, OFF at 0.1, 0.2, 0.3 s, 1 s
    each at 1 kHz. Columns ``test``, ``pulse_s``, ``t_s`` (s), ``p_tank_kpa`` (gauge kPa)."""
    cols: Dict[str, List[np.ndarray]] = {"test": [], "pulse_s": [], "t_s": [], "p_tank_kpa": []}
    for k, pulse in enumerate((0.1, 0.2, 0.3)):

        def gamma(t: float) -> float:
            if t < pulse:
                return min(1.0, t / tau_on)
            return max(0.0, min(1.0, pulse / tau_on) - (t - pulse) / tau_off)

        p = _vent(_P_ATM_PA + 200e3, _P_ATM_PA, 1e-3, lambda t, ph, pl: gamma(t) * _iso6358(0.15e-8, 0.3, ph, pl), 1000)
        cols["test"].append(np.full(p.size, f"pulse{k}", dtype=object))
        cols["pulse_s"].append(np.full(p.size, pulse))
        cols["t_s"].append(np.arange(p.size) * 1e-3)
        cols["p_tank_kpa"].append((p - _P_ATM_PA) / 1e3)
    return {k: np.concatenate(v) for k, v in cols.items()}


# -- module-level shortcuts ------------------------------------------------------------------


def embedded() -> List[str]:
    """The names of the systems built into airloop, the default first.

    >>> airloop.embedded()[0]
    'double_bellows'
    """
    return list(_core.embedded())


def load(path_or_name: str) -> System:
    """An embedded system by name (``embedded()``) or a system file by path.

    >>> airloop.load("double_bellows").description  # doctest: +ELLIPSIS
    '...'
    """
    return System.load(path_or_name)


def from_toml(text: str, label: str = "<string>") -> System:
    """``System.from_toml``: a system from a system file's text.

    >>> airloop.from_toml(airloop.load("double_bellows").to_toml()).name
    'double_bellows'
    """
    return System.from_toml(text, label)


def from_dict(d: Mapping[str, Any], label: str = "<dict>") -> System:
    """``System.from_dict``: a system from a dict of the file schema.

    >>> airloop.from_dict(airloop.load("double_bellows").to_dict()).tank
    'tank'
    """
    return System.from_dict(d, label)


def _system(s: Union[System, str]) -> System:
    return s if isinstance(s, System) else System.load(s)


def run(system: Union[System, str], mechanism: Optional[str] = None, **kw: Any) -> Run:
    """``System.run`` on a system or a system's name/path (keywords as there: ``p_high``,
    ``p_low``, ``dp`` kPa or Pa, ``duration`` s, ``events``, ``trace``).

    >>> airloop.run("double_bellows", "dido", duration="20 s").mechanism
    'dido'
    """
    return _system(system).run(mechanism, **kw)


def compare(system: Union[System, str] = "double_bellows", mechanisms: Optional[Iterable[str]] = None, **kw: Any) -> Comparison:
    """``System.compare`` on a system or a system's name/path: each mechanism at one working
    point, in parallel.

    >>> list(airloop.compare("double_bellows", duration="20 s").runs)
    ['dido', 'iear']
    """
    return _system(system).compare(mechanisms, **kw)


def sweep(system: Union[System, str], **kw: Any) -> Table:
    """``System.sweep`` on a system or a system's name/path: a grid of runs in parallel, one
    row per run (the contract's units).

    >>> len(airloop.sweep("double_bellows", p_high=["60 kPa", "70 kPa"], mechanisms=["dido"], duration="10 s"))
    2
    """
    return _system(system).sweep(**kw)
