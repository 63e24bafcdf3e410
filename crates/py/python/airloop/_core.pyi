"""Type stubs of airloop's native module (crates/py/src/lib.rs). Use the package `airloop`:
it wraps these into result objects, tables and numpy arrays."""

from typing import Any, Dict, List, Optional, Sequence, Tuple, Union

Quantity = Union[str, float, int]

__version__: str

class ConfigError(ValueError):
    """Bad input: a system file, a parameter or a run argument."""

    path: Optional[str]
    """The field, e.g. ``controller.p_high`` or ``p_low`` (a run argument), when known."""
    message: str
    """What is wrong and what is allowed."""
    file: Optional[str]
    line: Optional[int]
    column: Optional[int]

class SimulationError(RuntimeError):
    """A simulation that could not be carried out (integrator failure, step budget)."""

def row_fields() -> List[str]:
    """The result row's fields in the contract's order (the CLI's --json keys)."""

def row_content(row: str) -> str:
    """``row`` of a sweep by its canonical name (full or core); ConfigError on ``row`` otherwise."""

def embedded() -> List[str]:
    """The names of the embedded systems, the default first."""

def gauge_pa(text: str, p_atm_pa: float = 101325.0) -> float:
    """A gauge pressure, Pa, read as a system file reads it (``"75 kPa"``, ``"176 kPa abs"``)."""

def analyze_path(
    path: str, valve_power_w: Optional[float] = None, pump_power_w: Optional[float] = None, window_s: Optional[float] = None
) -> str:
    """``airloop analyze --json`` of a CSV log: the row as JSON text."""

def analyze_columns(
    names: List[str],
    columns: List[bytes],
    valve_power_w: Optional[float] = None,
    pump_power_w: Optional[float] = None,
    window_s: Optional[float] = None,
) -> str:
    """``airloop analyze --json`` of named f64 columns: the row as JSON text."""

class System:
    @staticmethod
    def load(path_or_name: str) -> "System": ...
    @staticmethod
    def from_toml(text: str, label: str = "<string>") -> "System": ...
    @staticmethod
    def from_json(json: str, label: str = "<dict>") -> "System": ...
    def toml(self) -> str: ...
    def resolved_toml(self) -> str: ...
    def resolved_json(self) -> str: ...
    def get_json(self, path: str) -> Optional[str]: ...
    def set(self, path: str, value: Union[Quantity, bool]) -> None:
        """Sets the value at ``path`` (full, ``controller.p_high``, or short, ``p_high``,
        ``tank.volume``, ``solenoid.tau_on``), through ``airloop_config::edit``; a number is
        SI (pressures gauge Pa)."""
    name: str
    description: str
    mechanisms: List[str]
    default_mechanism: str
    nodes: List[str]
    valves: List[str]
    passages: List[str]
    chambers: List[str]
    tank: str
    p_atm_pa: float
    duration_s: float
    pump_hysteresis_abs_pa: Optional[Tuple[float, float]]
    """(on below, off above), absolute Pa."""
    thresholds_abs_pa: Tuple[float, float, float]
    """(p_high, p_low, Δp), absolute Pa (Δp a difference)."""
    def run(
        self,
        mechanism: Optional[str] = None,
        p_high: Optional[Quantity] = None,
        p_low: Optional[Quantity] = None,
        dp: Optional[Quantity] = None,
        duration: Optional[Quantity] = None,
        events: bool = False,
        trace: bool = False,
    ) -> "RunResult": ...
    def compare(
        self,
        mechanisms: Optional[List[str]] = None,
        p_high: Optional[Quantity] = None,
        p_low: Optional[Quantity] = None,
        dp: Optional[Quantity] = None,
        duration: Optional[Quantity] = None,
        events: bool = False,
        trace: bool = False,
    ) -> List["RunResult"]: ...
    def sweep(
        self,
        p_high: Optional[Sequence[Quantity]] = None,
        dp: Optional[Sequence[Quantity]] = None,
        mechanisms: Optional[List[str]] = None,
        p_low: Optional[Quantity] = None,
        duration: Optional[Quantity] = None,
        events: bool = False,
        jobs: Optional[int] = None,
        max_runs: int = 10000,
        row: str = "full",
    ) -> str:
        """The rows as JSON text (the CLI's contract), in the grid's order; ``row``: full or core."""
    def grid(
        self,
        p_high: Optional[Sequence[Quantity]] = None,
        dp: Optional[Sequence[Quantity]] = None,
        mechanisms: Optional[List[str]] = None,
        max_runs: int = 10000,
    ) -> List[Tuple[str, float, float]]:
        """The sweep's working points, in its order: (mechanism, p_high, dp), gauge Pa."""

class RunResult:
    def row_json(self) -> str: ...
    def trace_names(self) -> Optional[Dict[str, Any]]: ...
    def trace_column(self, key: str) -> bytearray: ...
    def mass_account(self) -> Dict[str, Any]: ...
    def cycle_ends_s(self) -> List[float]: ...
    def final_p_abs_pa(self) -> List[float]: ...
    def energy(self) -> Dict[str, Any]: ...

class Cosim:
    def __init__(
        self,
        system: System,
        controller: bool = False,
        mechanism: Optional[str] = None,
        p_high: Optional[Quantity] = None,
        p_low: Optional[Quantity] = None,
        dp: Optional[Quantity] = None,
        duration: Optional[Quantity] = None,
    ) -> None: ...
    def step_to(self, t_s: float) -> None: ...
    def step(self, h_s: float) -> None: ...
    def reset(self) -> None: ...
    def set_valve(self, index: int, on: bool) -> None: ...
    def set_pump(self, on: bool) -> None: ...
    def set_commands(self, valves: Sequence[bool], pump: Optional[bool] = None) -> None: ...
    time: float
    stop_time: float
    controller_inside: bool
    node_names: List[str]
    valve_names: List[str]
    pump_on: bool
    pump_power_w: float
    valve_power_w: float
    cycles: int
    def pressures(self) -> List[float]:
        """Absolute pressure of each node, Pa."""
    def volumes(self) -> List[float]: ...
    def bending_angles(self) -> List[float]: ...
    def open_degrees(self) -> List[float]: ...
    def passage_flows(self) -> List[float]: ...
    def commands(self) -> List[bool]: ...
    def energy(self) -> Dict[str, Any]: ...
    def mass_account(self) -> Dict[str, Any]: ...

# Measured data. A log is one argument, (path, names, columns, test_codes, test_labels): a path,
# or column names with one f64 byte buffer each (and the `test` column as int64 codes and its
# labels; None for calibrate_system).
# Each returns the result as JSON text: {"kind", "primary", "models": {name: {"params":
# [{"name", "unit", "value", "std_uncertainty"}], "covariance": [k*k], "correlation_factor",
# "quality"}}, "snippet", ...}; airloop.FitResult wraps it.

LogArgs = Tuple[Optional[str], Optional[List[str]], Optional[List[bytes]], Optional[bytes], Optional[List[str]]]

def fit_pump(
    log: LogArgs,
    tank_volume: Quantity,
    degree: int = 3,
    power: bool = False,
    curve: str = "linear",
    max_log_bytes: int = ...,
) -> str:
    """``airloop fit pump`` (S35, S36); see ``airloop.fit_pump``."""

def fit_flow(
    log: LogArgs,
    upstream_volume: Quantity,
    model: str = "both",
    free_m: bool = False,
    name: str = "valve",
    max_log_bytes: int = ...,
) -> str:
    """``airloop fit flow`` (S37, S38); see ``airloop.fit_flow``."""

def fit_valve(
    log: LogArgs,
    tank_volume: Quantity,
    c: Quantity,
    b: float,
    m: Optional[float] = None,
    pulse: Optional[Quantity] = None,
    name: str = "valve",
    max_log_bytes: int = ...,
) -> str:
    """``airloop fit valve`` (S39–S41); see ``airloop.fit_valve``."""

def calibrate_system(
    system: System,
    log: LogArgs,
    free: List[str],
    mechanism: Optional[str] = None,
    nodes: Optional[List[str]] = None,
    start: Optional[Dict[str, Quantity]] = None,
    every: int = 1,
    max_iterations: int = 30,
    max_samples: int = ...,
    max_log_bytes: int = ...,
    system_mode: bool = False,
) -> str:
    """``airloop calibrate``; see ``airloop.calibrate``. Ctrl-C stops it."""
