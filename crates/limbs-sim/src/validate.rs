//! The one validation style of every config: `check(ok, field, value, expected)?` per
//! field, so that an invalid value is an error naming the dotted field, the value and the
//! valid range ([`crate::SimError::InvalidConfig`]).

use crate::error::{SimError, SimResult};

/// `Ok` when `ok`, else the error naming `field`, its `value` and the `expected` range.
pub(crate) fn check(
    ok: bool,
    field: &str,
    value: impl std::fmt::Display,
    expected: &str,
) -> SimResult<()> {
    if ok {
        Ok(())
    } else {
        Err(SimError::invalid(field, value, expected))
    }
}

/// A finite number greater than 0.
pub(crate) fn positive(field: &str, v: f32) -> SimResult<()> {
    check(v.is_finite() && v > 0.0, field, v, "a finite number > 0")
}

/// A finite number of at least 0.
pub(crate) fn non_negative(field: &str, v: f32) -> SimResult<()> {
    check(v.is_finite() && v >= 0.0, field, v, "a finite number >= 0")
}

/// Any finite number.
pub(crate) fn finite(field: &str, v: f32) -> SimResult<()> {
    check(v.is_finite(), field, v, "a finite number")
}
