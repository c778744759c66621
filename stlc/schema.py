"""Signal schemas: which signals an environment offers, their types, units, bounds and `dt`.

What goes in: a TOML file (`specs/<name>.schema.toml`) or plain Python data; for a `schema NAME`
line, the folders to look in (`SchemaSearch`, `find_schema`).
What comes out: a frozen `Schema`, the single source of truth that both the checker (which
names exist, with which type) and `mbrl` (which observation entry each signal reads) use.
This module is the one reader of schema files: the checker asks a `SchemaSearch` for the
schema a file names and reads nothing itself.

File format (every key but `name` and the signals' `name` is optional)::

    name = "cartpole"
    env = "CartPole-v0"        # the environment this schema describes
    dt = 0.02                  # seconds per step; enables `[0s, 2.5s]` intervals
    max_episode_steps = 200    # the episode length for `mbrl` (default: the env's own limit)
    env_kwargs = { }           # keyword arguments for `gymnasium.make(env, ...)`
    observation_keys = ["observation", "desired_goal"]  # Dict observations: the model state's
                               # keys, in order (default: every key, in the space's order)
    interpolation = "linear"   # timestamped traces (dense time): how the float signals run
                               # between samples, "constant" or "linear"; the schema is then
                               # checked and evaluated in dense time by default
    success = "info.is_success"  # `mbrl`: the env's own success of an episode, a key of the
                               # last step's `info` ("not info.crashed": its negation)

    [[signals]]                # one table per signal, in schema (= trace column) order
    name = "x"
    type = "float"             # "float" (default) or "bool"
    unit = "m"
    bounds = [-4.8, 4.8]
    source = "obs[0]"          # where an adapter reads it: obs[i] or <dict key>[i]
    description = "cart position"
    interpolation = "constant" # dense time: this signal's own interpolation, whatever the
                               # evaluation's (a gear is held, a speed is linear); a bool
                               # signal is always "constant"

Unknown keys are rejected, so a typo cannot silently drop information. A schema file may be
at most `MAX_SCHEMA_BYTES` long (read no further than that, so a device or a huge file cannot
hang the loader) and TOML nested too deeply for the reader is reported as E0401, like every
other malformed schema.
"""

from __future__ import annotations

import difflib
import math
import re
import tomllib
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any

from stlc.ast import NO_SPAN, Span
from stlc.diagnostics import Diagnostic, Source, StlError, normalize_newlines
from stlc.docs_links import doc_page
from stlc.source import open_source

IDENTIFIER = re.compile(r"[A-Za-z_][A-Za-z0-9_]*\Z")
SOURCE = re.compile(r"(?P<key>[A-Za-z_][A-Za-z0-9_]*)\[(?P<index>\d+)\]\Z")

MAX_SCHEMA_BYTES = 1 << 20
"""Largest schema file accepted (1 MiB, some 10 000 signals; reading it takes well under a
second). The shipped schemas are under 2 KiB."""

_SCHEMA_KEYS = {"name", "env", "dt", "description", "signals", "max_episode_steps",
                "env_kwargs", "observation_keys", "interpolation", "not_model_inputs",
                "not_model_targets", "success"}
SUCCESS = re.compile(r"(?P<negated>not\s+)?info\.(?P<key>[A-Za-z_][A-Za-z0-9_]*)\Z")
"""`success = "info.is_success"` / `"not info.crashed"`: the env's own success of an episode,
read from the `info` of its last step (for `mbrl`)."""
_SIGNAL_KEYS = {"name", "type", "unit", "bounds", "source", "description", "interpolation"}
INTERPOLATIONS = ("constant", "linear")
"""How a timestamped signal runs between two samples (docs/semantics.md, "Dense time")."""


@dataclass(frozen=True, slots=True)
class Signal:
    name: str
    type: str = "float"
    unit: str = ""
    bounds: tuple[float, float] | None = None
    source: str | None = None
    description: str = ""
    interpolation: str | None = None
    """Dense time: this signal's own interpolation, which wins over the evaluation's."""

    @property
    def source_key(self) -> tuple[str, int] | None:
        """`("obs", 0)` for `source = "obs[0]"`; None when the schema gives no source."""
        if self.source is None:
            return None
        m = SOURCE.match(self.source)
        assert m is not None  # validated on construction by `Schema.from_data`
        return m["key"], int(m["index"])


@dataclass(frozen=True, slots=True)
class Schema:
    """An environment's signals, in order; `index(name)` is the trace column of a signal.

    Examples:
        >>> import stlc
        >>> schema = stlc.Schema.load(stlc.find_schema("cartpole"))
        >>> schema.names, schema.index("theta"), schema.dt
        (('x', 'x_dot', 'theta', 'theta_dot'), 2, 0.02)
        >>> stlc.Schema.from_signals("mine", {"x": "float", "on": "bool"}).names
        ('x', 'on')
    """

    name: str
    signals: tuple[Signal, ...]
    dt: float | None = None
    env: str = ""
    description: str = ""
    path: str = ""
    max_episode_steps: int | None = None
    env_kwargs: Mapping[str, Any] = field(default_factory=dict, compare=False, repr=False)
    observation_keys: tuple[str, ...] = ()
    interpolation: str | None = None
    """Dense time: the interpolation of the float signals without their own, when an
    evaluation names none; a schema with one is a timestamped schema (checked for dense
    time)."""
    not_model_inputs: tuple[str, ...] = ()
    """`mbrl`: state entries (named like sources, `obs[8]`) the dynamics model does not read"""
    not_model_targets: tuple[str, ...] = ()
    """`mbrl`: state entries the dynamics model does not predict (held at their last value)"""
    success: str = ""
    """`mbrl`: what the env's own success of an episode is, `info.KEY` or `not info.KEY` of
    its last step's `info` (`SUCCESS`); empty: the adapter's own notion (or none)."""
    _by_name: dict[str, int] = field(default_factory=dict, compare=False, repr=False)

    def __post_init__(self) -> None:
        self._by_name.update({s.name: i for i, s in enumerate(self.signals)})

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(s.name for s in self.signals)

    def __contains__(self, name: object) -> bool:
        return name in self._by_name

    def __getitem__(self, name: str) -> Signal:
        return self.signals[self._by_name[name]]

    def index(self, name: str) -> int:
        return self._by_name[name]

    @classmethod
    def from_signals(
        cls, name: str, signals: Iterable[tuple[str, str]] | Mapping[str, str],
        dt: float | None = None,
    ) -> Schema:
        """A schema from `(name, type)` pairs, e.g. `Schema.from_signals("s", {"x": "float"})`."""
        items = signals.items() if isinstance(signals, Mapping) else signals
        return cls.from_data({"name": name, "dt": dt,
                              "signals": [{"name": n, "type": t} for n, t in items]})

    @classmethod
    def from_data(cls, data: Mapping[str, Any], path: str = "",
                  text: str | None = None) -> Schema:
        """Validate plain data (as read from TOML) into a schema; all problems in one error.

        With `text`, the file's TOML, an unknown key is located at its line with a caret."""
        errors = _Problems()
        for key in sorted(set(data) - _SCHEMA_KEYS):
            errors.unknown_key(f"unknown key `{key}` (expected one of {_keys(_SCHEMA_KEYS)})",
                               key, _SCHEMA_KEYS, None)
        name = data.get("name")
        if not isinstance(name, str) or not IDENTIFIER.match(name):
            errors.append("`name` must be an identifier such as `cartpole`")
            name = "<unnamed>"
        dt = _dt(data.get("dt"), errors)
        for key in ("env", "description"):
            if key in data and not isinstance(data[key], str):
                errors.append(f"`{key}` must be a string, not {_kind(data[key])}")
        signals = _signals(data.get("signals", []), errors)
        if not signals and not errors:
            errors.append("a schema needs at least one `[[signals]]` table")
        limit = _max_episode_steps(data.get("max_episode_steps"), errors)
        env_kwargs = _env_kwargs(data.get("env_kwargs", {}), errors)
        keys = _observation_keys(data.get("observation_keys", []), errors)
        interpolation = _interpolation(data.get("interpolation"), "", errors)
        not_inputs = _state_entries(data.get("not_model_inputs", []), "not_model_inputs", errors)
        not_targets = _state_entries(data.get("not_model_targets", []), "not_model_targets",
                                     errors)
        success = _success(data.get("success"), errors)
        if errors:
            located = [errors.located(i, text) for i in range(len(errors))]
            raise StlError([
                Diagnostic("E0401", f"invalid schema: {e}", span, label, path=path,
                           help=f"see {doc_page('schemas')} for the schema format")
                for e, (span, label) in zip(errors, located, strict=True)
            ], [Source(path, text)] if text is not None and any(
                span is not NO_SPAN for span, _ in located) else [])
        return cls(name, tuple(signals), dt, _text(data.get("env")),
                   _text(data.get("description")), path, limit, env_kwargs, keys,
                   interpolation, not_inputs, not_targets, success)

    @classmethod
    def load(cls, path: str | Path) -> Schema:
        """Read a schema file, reporting TOML and content errors as diagnostics."""
        p = Path(path)
        try:
            with open_source(p) as f:  # a FIFO without a writer is refused, not waited on
                raw = f.read(MAX_SCHEMA_BYTES + 1)
            text = normalize_newlines(raw.decode("utf-8"))
        except (OSError, UnicodeDecodeError) as exc:
            raise StlError([Diagnostic("E0402", f"cannot read schema: {exc}", path=str(p))]) \
                from None
        if len(raw) > MAX_SCHEMA_BYTES:
            raise StlError([Diagnostic(
                "E0401", f"invalid schema: the file is larger than {MAX_SCHEMA_BYTES:,} bytes",
                path=str(p), help="a schema lists signals; it is never this large")])
        try:
            data = tomllib.loads(text)
        except RecursionError:
            raise StlError([Diagnostic(
                "E0401", "invalid schema: arrays or tables are nested too deeply to read",
                path=str(p), help="a schema needs two levels: `[[signals]]` tables holding "
                                  "strings, numbers and `bounds = [low, high]`")]) from None
        except tomllib.TOMLDecodeError as exc:
            m = re.search(r"line (\d+), column (\d+)", str(exc))
            line, col = (int(m[1]), int(m[2])) if m else (0, 0)
            span = Span(0, 0, line, col, line, col + 1)
            raise StlError(
                [Diagnostic("E0401", f"invalid schema: {str(exc).split(' (at')[0].lower()}",
                            span, path=str(p), help="the schema must be valid TOML")],
                [Source(str(p), text)],
            ) from None
        return cls.from_data(data, str(p), text)


# --------------------------------------------------------------------------------------------
# The parts of `Schema.from_data`: each validates one key, appends its problems to `errors`
# (in the order the file's keys are documented) and returns the value to keep.
# --------------------------------------------------------------------------------------------


def _dt(dt: object, errors: _Problems) -> float | None:
    if dt is None:
        return None
    if isinstance(dt, str):  # a placeholder such as the one `mbrl init` writes
        errors.at_key(f"`dt` is not set ({_shown(dt)}): write the env's seconds per step "
                      "(`dt = 0.05`, from its documentation), or delete the line to count "
                      "time in steps", "dt", "a placeholder to fill in")
        return None
    if isinstance(dt, bool) or not isinstance(dt, int | float) or not dt > 0 \
            or not math.isfinite(dt):
        errors.append(f"`dt` must be a positive number of seconds, not {_shown(dt)}")
        return None
    return float(dt)


class _Problems(list[str]):
    """The problems of one schema, in order; an unknown key also keeps what locates it."""

    def __init__(self) -> None:
        super().__init__()
        self.keys: dict[int, tuple[str, frozenset[str], int | None]] = {}
        self.labels: dict[int, tuple[str, str]] = {}

    def at_key(self, message: str, key: str, label: str) -> None:
        """A problem with the value of top-level `key`, located at its line with `label`."""
        self.labels[len(self)] = (key, label)
        self.append(message)

    def unknown_key(self, message: str, key: str, known: set[str], signal: int | None) -> None:
        """`key` (not one of `known`) of the top level (`signal` None) or of a signal table."""
        self.keys[len(self)] = (key, frozenset(known), signal)
        self.append(message)

    def located(self, i: int, text: str | None) -> tuple[Span, str]:
        """Problem `i`'s span in `text` and its caret label ("did you mean ..."), when known."""
        if i in self.labels and text is not None:
            key, label = self.labels[i]
            span = _key_span(text, key, None)
            return (span, label) if span is not NO_SPAN else (NO_SPAN, "")
        if i not in self.keys or text is None:
            return NO_SPAN, ""
        key, known, signal = self.keys[i]
        span = _key_span(text, key, signal)
        if span is NO_SPAN:
            return NO_SPAN, ""
        close = difflib.get_close_matches(key, sorted(known), n=1)
        return span, f"did you mean `{close[0]}`?" if close else "not a schema key"


_TABLE_HEADER = re.compile(r"\s*\[")
_SIGNALS_HEADER = re.compile(r"\s*\[\[\s*signals\s*\]\]")


def _key_span(text: str, key: str, signal: int | None) -> Span:
    """Where `key = ...` is written: at the top level (`signal` None) or in the `signal`-th
    (0-based) `[[signals]]` table; NO_SPAN when it is written another way (an inline table,
    a dotted or quoted key)."""
    assignment = re.compile(rf"\s*({re.escape(key)})\s*=")
    table: int | None = None  # the signal table a line is in; None: the top level
    tables = offset = 0
    for number, line in enumerate(text.split("\n"), start=1):
        if _SIGNALS_HEADER.match(line):
            table, tables = tables, tables + 1
        elif _TABLE_HEADER.match(line):
            table = -1  # another table: neither the top level nor a signal
        else:
            m = assignment.match(line)
            if m and table == signal:
                start, end = m.span(1)
                return Span(offset + start, offset + end, number, start + 1, number, end + 1)
        offset += len(line) + 1
    return NO_SPAN


def _success(success: object, errors: _Problems) -> str:
    if success is None:
        return ""
    if not isinstance(success, str) or not SUCCESS.match(success.strip()):
        errors.at_key(f"`success` must name a key of the env's `info`, as "
                      f"`\"info.is_success\"` or `\"not info.crashed\"`, not "
                      f"{_shown(success)}", "success", "`info.KEY` or `not info.KEY`")
        return ""
    return " ".join(success.split())


def _signals(raw_signals: object, errors: _Problems) -> list[Signal]:
    if not isinstance(raw_signals, list):
        errors.append("`signals` must be an array of tables (`[[signals]]`)")
        return []
    signals: list[Signal] = []
    seen: set[str] = set()
    for i, raw in enumerate(raw_signals):
        signal = _signal(raw, i, seen, errors)
        if signal is not None:
            signals.append(signal)
    return signals


def _signal(raw: object, index: int, seen: set[str], errors: _Problems) -> Signal | None:
    """The `index`-th `[[signals]]` table; None when it is not a table or has no valid name."""
    where = f"signal {index + 1}"
    if not isinstance(raw, dict):
        errors.append(f"{where}: must be a table")
        return None
    for key in sorted(set(raw) - _SIGNAL_KEYS):
        message = f"{where}: unknown key `{key}` (expected one of {_keys(_SIGNAL_KEYS)})"
        errors.unknown_key(message, key, _SIGNAL_KEYS, index)
    sname = raw.get("name")
    if not isinstance(sname, str) or not IDENTIFIER.match(sname):
        errors.append(f"{where}: `name` must be an identifier, not {_shown(sname)}")
        return None
    where = f"signal `{sname}`"
    if sname in seen:
        errors.append(f"{where}: declared twice")
    seen.add(sname)
    for key in ("unit", "description"):
        if key in raw and not isinstance(raw[key], str):
            errors.append(f"{where}: `{key}` must be a string, not {_kind(raw[key])}")
    stype = raw.get("type", "float")
    if stype not in ("float", "bool"):
        errors.append(f"{where}: `type` must be \"float\" or \"bool\", not "
                      f"{_shown(stype)}")
    bounds = _bounds(raw.get("bounds"), where, errors)
    source = raw.get("source")
    if source is not None and (not isinstance(source, str) or not SOURCE.match(source)):
        errors.append(f"{where}: `source` must look like `obs[0]` or "
                      f"`desired_goal[2]`, not {_shown(source)}")
        source = None
    interpolation = _interpolation(raw.get("interpolation"), f"{where}: ", errors)
    if stype == "bool" and interpolation == "linear":
        errors.append(f"{where}: a bool signal is always held between samples: "
                      "`interpolation` can only be \"constant\" here")
    return Signal(sname, str(stype), _text(raw.get("unit")), bounds, source,
                  _text(raw.get("description")), interpolation)


def _interpolation(value: object, where: str, errors: list[str]) -> str | None:
    if value is None:
        return None
    if value not in INTERPOLATIONS:
        errors.append(f"{where}`interpolation` must be \"constant\" or \"linear\", not "
                      f"{_shown(value)}")
        return None
    return str(value)


def _bounds(bounds: object, where: str, errors: list[str]) -> tuple[float, float] | None:
    if bounds is None:
        return None
    if (not isinstance(bounds, list) or len(bounds) != 2
            or not all(isinstance(b, int | float) and not isinstance(b, bool) for b in bounds)
            or not bounds[0] <= bounds[1]):
        errors.append(f"{where}: `bounds` must be `[low, high]` with low <= high")
        return None
    return (float(bounds[0]), float(bounds[1]))


def _max_episode_steps(limit: object, errors: list[str]) -> int | None:
    if limit is None:
        return None
    if isinstance(limit, bool) or not isinstance(limit, int) or not 0 < limit < 2**31:
        errors.append(f"`max_episode_steps` must be a positive whole number, not {limit!r}")
        return None
    return limit


def _env_kwargs(env_kwargs: object, errors: list[str]) -> dict[str, Any]:
    if not isinstance(env_kwargs, dict) or not all(IDENTIFIER.match(k) for k in env_kwargs):
        errors.append("`env_kwargs` must be a table of keyword arguments "
                      "(`env_kwargs = { render_mode = \"rgb_array\" }`)")
        return {}
    return dict(env_kwargs)


def _observation_keys(keys: object, errors: list[str]) -> tuple[str, ...]:
    if not isinstance(keys, list) or not all(isinstance(k, str) and k for k in keys) \
            or len(set(keys)) != len(keys):
        errors.append("`observation_keys` must be a list of distinct Dict observation keys "
                      "such as `[\"observation\", \"desired_goal\"]`")
        return ()
    return tuple(keys)


def _state_entries(entries: object, key: str, errors: list[str]) -> tuple[str, ...]:
    if not isinstance(entries, list) or not all(isinstance(e, str) and e for e in entries) \
            or len(set(entries)) != len(entries):
        errors.append(f"`{key}` must be a list of distinct state entries named like sources, "
                      "such as `[\"obs[8]\"]`")
        return ()
    return tuple(entries)


def _text(value: object) -> str:
    return value if isinstance(value, str) else ""


def _kind(value: object) -> str:
    """What a TOML value is, for messages (never its text: it may be huge or deeply nested)."""
    return {bool: "a boolean", int: "an integer", float: "a number", list: "an array",
            dict: "a table"}.get(type(value), type(value).__name__)


def _shown(value: object) -> str:
    """A short rendering of a TOML value for messages: strings and numbers quoted, anything
    nested named by its kind, so a deep array never reaches `repr`'s recursion."""
    if isinstance(value, str):
        return repr(value) if len(value) <= 40 else repr(value[:37]) + "..."
    if isinstance(value, bool | int | float) or value is None:
        return repr(value)
    return _kind(value)


def _keys(keys: set[str]) -> str:
    return ", ".join(f"`{k}`" for k in sorted(keys))


def shipped_specs_dir() -> Path:
    """The folder of shipped schemas and specs: the package `stlc.specs` (`specs/` here).

    `stlc.specs` is a regular package (it has an `__init__.py`), so `importlib.resources`
    gives its one folder on disk in a wheel install, an editable install and a checkout alike.

    Examples:
        >>> import stlc
        >>> folder = stlc.shipped_specs_dir()
        >>> (folder / "cartpole.stl").is_file(), (folder / "cartpole.schema.toml").is_file()
        (True, True)
    """
    root = resources.files("stlc.specs")
    if isinstance(root, Path) and root.is_dir():
        return root
    raise RuntimeError(f"stlc's shipped specs are not a folder on disk ({root!r}); "
                       "install stlc from a wheel or a checkout, not a zip")


def find_schema(name: str, search: Iterable[Path] = ()) -> Path | None:
    """Where `schema <name>` points: `<dir>/<name>.schema.toml` in `search`, then the shipped.

    Examples:
        >>> import stlc
        >>> stlc.find_schema("cartpole").name
        'cartpole.schema.toml'
        >>> stlc.find_schema("no-such-schema") is None
        True
    """
    for folder in (*search, shipped_specs_dir()):
        candidate = Path(folder) / f"{name}.schema.toml"
        if candidate.is_file():
            return candidate
    return None


def available_schemas(search: Iterable[Path] = ()) -> list[str]:
    names: set[str] = set()
    for folder in (*search, shipped_specs_dir()):
        names.update(p.name.removesuffix(".schema.toml")
                     for p in Path(folder).glob("*.schema.toml"))
    return sorted(names)


@dataclass(frozen=True, slots=True)
class SchemaSearch:
    """What a file's `schema NAME` line means, and the one reader of it for the checker.

    `NAME.schema.toml` is looked for in each of `folders` in turn, then in the shipped specs
    (`find_schema`); the checker asks `load` and, when nothing is found, `names`, so it reads
    no file itself.
    """

    folders: tuple[Path, ...] = ()

    @classmethod
    def of(cls, folders: Iterable[str | Path]) -> SchemaSearch:
        return cls(tuple(Path(f) for f in folders))

    def load(self, name: str) -> Schema | None:
        """The schema `schema <name>` names; None when no folder holds it; `StlError` (E0401,
        E0402) when the file found cannot be read or is not a valid schema."""
        found = find_schema(name, self.folders)
        return None if found is None else Schema.load(found)

    def names(self) -> list[str]:
        """Every schema name these folders and the shipped specs hold, sorted."""
        return available_schemas(self.folders)
