"""Re-export of :mod:`slambase.validation`, the one definition (kept for old imports)."""

from slambase.validation import (  # noqa: F401
    as_finite_array,
    check_bool,
    check_covariance,
    check_scalar,
    fmt,
    fmt_bound,
)
