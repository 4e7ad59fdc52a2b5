"""One place for input checks, so that every message has the same form.

"<name>: expected shape (n, m) but received (p, q)", "<name> must be symmetric positive definite; smallest eigenvalue
−0.3", and so on. Every check returns the validated value as a float array (a fresh copy) so callers can use it directly.
"""

from __future__ import annotations

import numpy as np

from controller.errors import ConfigError, ShapeError

#: relative tolerance on symmetry ‖X − Xᵀ‖ ≤ tol·max(1, ‖X‖)
SYMMETRY_RTOL = 1e-10


def check_shape(value, shape: tuple[int, ...], name: str) -> np.ndarray:
    """Return ``value`` as a finite float array of exactly ``shape``; raise ShapeError/ConfigError otherwise."""
    try:
        arr = np.array(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ConfigError(
            f"{name}: expected a numeric array of shape {shape} but received {value!r}"
        ) from exc
    if arr.shape != tuple(shape):
        raise ShapeError(f"{name}: expected shape {tuple(shape)} but received {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ConfigError(f"{name}: every entry must be finite; received non-finite entries")
    return arr


def _check_symmetric(arr: np.ndarray, name: str) -> None:
    if arr.ndim != 2 or arr.shape[0] != arr.shape[1]:
        raise ShapeError(f"{name}: expected a square matrix but received shape {arr.shape}")
    scale = max(1.0, float(np.linalg.norm(arr)))
    asym = float(np.linalg.norm(arr - arr.T))
    if asym > SYMMETRY_RTOL * scale:
        raise ConfigError(f"{name} must be symmetric; ‖X − Xᵀ‖ = {asym:.3g}")


def check_spd(value, shape: tuple[int, int], name: str) -> np.ndarray:
    """Return ``value`` as a symmetric positive definite matrix of ``shape``."""
    arr = check_shape(value, shape, name)
    _check_symmetric(arr, name)
    lam = float(np.linalg.eigvalsh(arr).min())
    if lam <= 0.0:
        raise ConfigError(f"{name} must be symmetric positive definite; smallest eigenvalue {lam:.3g}")
    return arr


def check_psd(value, shape: tuple[int, int], name: str) -> np.ndarray:
    """Return ``value`` as a symmetric positive semi-definite matrix of ``shape`` (eigenvalues ≥ −1e-12·‖X‖)."""
    arr = check_shape(value, shape, name)
    _check_symmetric(arr, name)
    lam = float(np.linalg.eigvalsh(arr).min())
    if lam < -1e-12 * max(1.0, float(np.linalg.norm(arr))):
        raise ConfigError(f"{name} must be symmetric positive semi-definite; smallest eigenvalue {lam:.3g}")
    return arr


def check_positive(value, name: str) -> float:
    """Return ``value`` as a finite float > 0."""
    try:
        v = float(value)
    except (TypeError, ValueError) as exc:
        raise ConfigError(f"{name}: expected a positive number but received {value!r}") from exc
    if not np.isfinite(v) or v <= 0.0:
        raise ConfigError(f"{name} must be > 0; received {value!r}")
    return v


def check_n_robots(value) -> int:
    """Return ``value`` as an int ≥ 2."""
    if isinstance(value, bool) or not isinstance(value, int | np.integer) or int(value) < 2:
        raise ConfigError(f"n_robots must be an integer >= 2; received {value!r}")
    return int(value)


def as_weight_matrix(value, n: int, name: str, definite: bool) -> np.ndarray:
    """Expand a scalar weight w to w·I (n × n), or check a full n × n matrix; SPD if ``definite`` else PSD."""
    arr = np.asarray(value, dtype=float) if not isinstance(value, str) else None
    if arr is None:
        raise ConfigError(f"{name}: expected a number or an ({n}, {n}) matrix but received {value!r}")
    if arr.ndim == 0:
        arr = float(arr) * np.eye(n)
    return check_spd(arr, (n, n), name) if definite else check_psd(arr, (n, n), name)
