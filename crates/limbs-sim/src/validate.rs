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

/// A finite number in `(0, max]`, with `unit` in the message (`"m"`, `"N·m"`).
pub(crate) fn positive_at_most(field: &str, v: f32, max: f32, unit: &str) -> SimResult<()> {
    check(
        v.is_finite() && v > 0.0 && v <= max,
        field,
        v,
        &format!("a number in (0, {max}] {unit}"),
    )
}

/// A finite number in `[0, max]`, with `unit` in the message.
pub(crate) fn non_negative_at_most(field: &str, v: f32, max: f32, unit: &str) -> SimResult<()> {
    check(
        v.is_finite() && (0.0..=max).contains(&v),
        field,
        v,
        &format!("a number in [0, {max}] {unit}"),
    )
}
