"""One place for input checks, so that every message has the same form.

"<name>: expected shape (n, m) but received (p, q)", "<name> must be symmetric positive definite; smallest eigenvalue
−0.3", and so on. Every check returns the validated value so callers can use it directly: an array check a fresh
float array, :func:`check_number` a float, :func:`check_integer` an int, :func:`check_flag` a bool.

Every TOML table (a scenario's, a configuration file's, a sweep's, a controller's parameters) is read by
:func:`read_table`: "<where>: unknown key(s) 'x', 'y'; valid keys: a, b, c", "<where>: missing key(s) 'a'; required
keys: a, b", "<where>: expected a table; received 3", with ``where`` the table's dotted path (``imperfections.sensor``,
``axes[2]``); the frozen dataclass it builds checks the values, in its own ``__post_init__``.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Mapping, Sequence
from typing import Any

import numpy as np

from coopsim.errors import ConfigError, ShapeError

#: relative tolerance on symmetry ‖X − Xᵀ‖ ≤ tol·max(1, ‖X‖)
SYMMETRY_RTOL = 1e-10


def _format_shape(shape: tuple) -> str:
    return "(" + ", ".join(map(str, shape)) + ("," if len(shape) == 1 else "") + ")"


def check_shape(value, shape: tuple[int | str, ...], name: str) -> np.ndarray:
    """Return ``value`` as a finite float array of ``shape``; raise ShapeError/ConfigError otherwise.

    A ``str`` entry of ``shape`` is a named dimension of any size: ``("S", 18)`` accepts (5, 18) and (1, 18).
    """
    try:
        arr = np.array(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ConfigError(
            f"{name}: expected a numeric array of shape {_format_shape(shape)} but received {value!r}"
        ) from exc
    if arr.ndim != len(shape) or any(
        not isinstance(d, str) and n != d for n, d in zip(arr.shape, shape, strict=True)
    ):
        raise ShapeError(f"{name}: expected shape {_format_shape(shape)} but received {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ConfigError(f"{name}: every entry must be finite; received non-finite entries")
    return arr


def _check_symmetric(arr: np.ndarray, name: str) -> None:
    if arr.ndim != 2 or arr.shape[0] != arr.shape[1]:
        raise ShapeError(f"{name}: expected a square matrix but received shape {arr.shape}")
    tol = SYMMETRY_RTOL * max(1.0, float(np.linalg.norm(arr)))
    asym = float(np.linalg.norm(arr - arr.T))
    if asym > tol:
        raise ConfigError(f"{name} must be symmetric; expected ‖X − Xᵀ‖ <= {tol:.3g}, received {asym:.3g}")


def _check_definite(value, shape: tuple[int, int], name: str, strict: bool) -> np.ndarray:
    arr = check_shape(value, shape, name)
    _check_symmetric(arr, name)
    lam = float(np.linalg.eigvalsh(arr).min())
    ok = lam > 0.0 if strict else lam >= -1e-12 * max(1.0, float(np.linalg.norm(arr)))
    if not ok:
        kind, bound = ("definite", "> 0") if strict else ("semi-definite", ">= 0")
        raise ConfigError(
            f"{name} must be symmetric positive {kind}; expected every eigenvalue {bound}, "
            f"received smallest eigenvalue {lam:.3g}"
        )
    return arr


def check_spd(value, shape: tuple[int, int], name: str) -> np.ndarray:
    """Return ``value`` as a symmetric positive definite matrix of ``shape``."""
    return _check_definite(value, shape, name, strict=True)


def check_psd(value, shape: tuple[int, int], name: str) -> np.ndarray:
    """Return ``value`` as a symmetric positive semi-definite matrix of ``shape`` (eigenvalues ≥ −1e-12·‖X‖)."""
    return _check_definite(value, shape, name, strict=False)


def _as_float(value, name: str, expected: str) -> float:
    if isinstance(value, bool | str):
        raise ConfigError(f"{name}: expected {expected} but received {value!r}")
    try:
        v = float(value)
    except (TypeError, ValueError) as exc:
        raise ConfigError(f"{name}: expected {expected} but received {value!r}") from exc
    if not np.isfinite(v):
        raise ConfigError(f"{name}: expected {expected} but received {value!r}")
    return v


def check_number(value, name: str, minimum: float | None = None, strict: bool = False) -> float:
    """Return ``value`` as a float: a real number (not a bool or a string), finite, and ≥ ``minimum`` (> it when
    ``strict``); otherwise ConfigError "<name> must be a finite number[ >= m | > m]; received <value>"."""
    ok = not isinstance(value, bool) and isinstance(value, int | float | np.integer | np.floating) \
        and bool(np.isfinite(value))
    if ok and minimum is not None:
        ok = value > minimum if strict else value >= minimum
    if not ok:
        bound = "" if minimum is None else f" {'>' if strict else '>='} {minimum:g}"
        raise ConfigError(f"{name} must be a finite number{bound}; received {value!r}")
    return float(value)


def check_positive(value, name: str) -> float:
    """Return ``value`` as a finite float > 0."""
    v = _as_float(value, name, "a positive number")
    if v <= 0.0:
        raise ConfigError(f"{name} must be > 0; received {value!r}")
    return v


def check_nonnegative(value, name: str) -> float:
    """Return ``value`` as a finite float ≥ 0."""
    v = _as_float(value, name, "a number >= 0")
    if v < 0.0:
        raise ConfigError(f"{name} must be >= 0; received {value!r}")
    return v


def check_integer(value, name: str, minimum: int) -> int:
    """Return ``value`` as an int ≥ ``minimum`` (bools and floats are refused)."""
    if isinstance(value, bool) or not isinstance(value, int | np.integer) or int(value) < minimum:
        raise ConfigError(f"{name} must be an integer >= {minimum}; received {value!r}")
    return int(value)


def freeze(value, numeric: bool = False):
    """Nested lists, tuples and arrays → nested tuples (hashable, comparable: what a frozen config holds); numpy
    scalars → Python scalars; with ``numeric``, every leaf a float (the value read as a float array first)."""
    if numeric:
        value = np.asarray(value, dtype=float)
    if isinstance(value, np.ndarray):
        return value.item() if value.ndim == 0 else tuple(freeze(v) for v in value)
    if isinstance(value, list | tuple):
        return tuple(freeze(v) for v in value)
    return value.item() if isinstance(value, np.generic) else value


def check_flag(value, name: str) -> bool:
    """Return ``value`` as a bool (True/False only: 0, 1 and strings are refused)."""
    if not isinstance(value, bool | np.bool_):
        raise ConfigError(f"{name} must be true or false; received {value!r}")
    return bool(value)


def check_n_robots(value) -> int:
    """Return ``value`` as an int ≥ 2."""
    return check_integer(value, "n_robots", 2)


def as_weight_matrix(value, n: int, name: str, definite: bool) -> np.ndarray:
    """Expand a scalar weight w to w·I (n × n), or check a full n × n matrix; SPD if ``definite`` else PSD."""
    if np.ndim(value) == 0:
        value = _as_float(value, name, f"a number or an ({n}, {n}) matrix") * np.eye(n)
    return check_spd(value, (n, n), name) if definite else check_psd(value, (n, n), name)


def read_toml_file(path, kind: str) -> dict:
    """The tables of the TOML file ``path``; ConfigError naming the ``kind`` of file ("scenario file", ...) when it
    is a directory, missing, unreadable or not valid TOML."""
    import tomllib
    from pathlib import Path

    path = Path(path)
    if path.is_dir():
        raise ConfigError(f"{kind} {str(path)!r} is a directory; expected a TOML file")
    try:
        with path.open("rb") as fh:
            return tomllib.load(fh)
    except FileNotFoundError as exc:
        raise ConfigError(f"{kind} {str(path)!r} does not exist") from exc
    except OSError as exc:
        raise ConfigError(f"{kind} {str(path)!r} cannot be read: {exc.strerror or exc}") from exc
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise ConfigError(f"{kind} {str(path)!r} is not valid TOML: {exc}") from exc


# --- TOML tables ------------------------------------------------------------------------------------------------
Convert = Callable[[Any, str], Any]
"""``convert(value, where)`` → the value a table's key holds, as its dataclass field takes it; ``where`` is the key's
dotted path (``imperfections.sensor``), to be passed on to a nested :func:`read_table`."""


def check_table(values: Any, where: str, expected: str = "a table") -> Mapping:
    """``values`` if it is a table (a Mapping); otherwise ConfigError "<where>: expected <expected>; received …"."""
    if not isinstance(values, Mapping):
        raise ConfigError(f"{_prefix(where)}expected {expected}; received {values!r}")
    return values


def read_table(values: Any, target: type | Sequence[str], where: str, *, base: Any = None,
               required: Sequence[str] = (), convert: Convert | Mapping[str, Convert] | None = None,
               noun: str = "key", note: str = "", expected: str = "a table") -> Any:
    """One TOML table ``values`` read into ``target``: a frozen dataclass (its init fields are the valid keys; built as
    ``target(**values)``, or ``dataclasses.replace(base, **values)`` over ``base``) or a sequence of the valid keys
    (a checked ``dict`` copy is returned). In this order, ConfigError

    - "<where>: expected <expected>; received …" unless ``values`` is a Mapping;
    - "<where>: unknown key(s) 'x', 'y'[ <note>]; valid keys: a, b, c" (unknown keys sorted, valid ones in
      declaration order, ``none`` if there are none);
    - "<where>: missing key(s) 'a'; required keys: a, b" for ``required``, and, for a dataclass without ``base``,
      its fields that have no default;
    - "<where>: <the TypeError>" if building the dataclass raises TypeError (a ConfigError of its ``__post_init__``
      passes unchanged: the dataclass checks the values, once).

    ``convert``: one ``convert(value, where)`` for every value, or one per key (of the keys present), with ``where``
    the key's dotted path "<where>.<key>". ``noun`` names a key in the messages ("parameter": "unknown
    parameter(s) …; valid parameters: …"; "configuration key": "unknown configuration key(s) …; valid keys: …").
    An empty ``where`` leaves the "<where>: " prefix out (a caller adds the file's name)."""
    values = check_table(values, where, expected)
    is_dataclass = isinstance(target, type) and dataclasses.is_dataclass(target)
    fields = [f for f in dataclasses.fields(target) if f.init] if is_dataclass else []
    valid = tuple(f.name for f in fields) if is_dataclass else tuple(target)
    plural = f"{noun.split()[-1]}s"
    unknown = sorted(set(values) - set(valid), key=str)
    if unknown:
        raise ConfigError(f"{_prefix(where)}unknown {noun}(s) {', '.join(map(repr, unknown))}"
                          f"{' ' + note if note else ''}; valid {plural}: {', '.join(valid) or 'none'}")
    needed = list(dict.fromkeys([*required, *(
        f.name for f in fields if base is None and f.default is dataclasses.MISSING
        and f.default_factory is dataclasses.MISSING)]))
    missing = [k for k in needed if k not in values]
    if missing:
        raise ConfigError(f"{_prefix(where)}missing {noun}(s) {', '.join(map(repr, missing))}; required {plural}: "
                          f"{', '.join(needed)}")
    out = dict(values)
    if convert is not None:
        for key, value in out.items():
            fn = convert.get(key) if isinstance(convert, Mapping) else convert
            if fn is not None:
                out[key] = fn(value, f"{where}.{key}" if where else str(key))
    if not is_dataclass:
        return out
    try:
        return target(**out) if base is None else dataclasses.replace(base, **out)
    except TypeError as exc:  # a value of a kind no check names (e.g. a table where a number belongs)
        raise ConfigError(f"{_prefix(where)}{exc}") from exc


def _prefix(where: str) -> str:
    return f"{where}: " if where else ""
