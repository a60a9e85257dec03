//! The ranges parameters must lie in, and the error that names a parameter outside its range.
//!
//! Each parameter type (`RobotGeometry`, `ControllerParams`, `CameraParams`, `PhysicsParams`, …)
//! validates itself with these helpers and states each bound's reason in the field's doc line; the
//! scenario reader prefixes the field with its table and adds the file, line and column. Bounds are
//! physical (what a desk-top robot moving a sheet can be) and numerical (what f64 arithmetic and a
//! run of bounded length can resolve): a value outside them is refused before anything runs.
//!
//! Also here: `exact`, which makes a fixed-size array refuse elements beyond its length instead of
//! ignoring them. Not here: checks that relate several parameters (the scenario does those).

use serde::{Deserialize, Deserializer};
use thiserror::Error;

/// A parameter out of its range: its field (`dt_s`, `drivetrain[2].torque_limit_nm`), its value as
/// written, and what it must be.
#[derive(Debug, Error, Clone, PartialEq)]
#[error("`{field}` = {value}: {reason}")]
pub struct ParamError {
    pub(crate) field: String,
    pub(crate) value: String,
    pub(crate) reason: String,
}

impl ParamError {
    pub(crate) fn new(
        field: impl Into<String>,
        value: impl std::fmt::Debug,
        reason: impl Into<String>,
    ) -> Self {
        Self {
            field: field.into(),
            value: format!("{value:?}"),
            reason: reason.into(),
        }
    }

    /// The same error with `prefix.` in front of its field (`drivetrain[1]` + `torque_limit_nm`).
    pub(crate) fn within(mut self, prefix: &str) -> Self {
        self.field = format!("{prefix}.{}", self.field);
        self
    }
}

/// `v` must be finite and in `[min, max]` (`unit` names the unit in the message).
pub(crate) fn range(field: &str, v: f64, min: f64, max: f64, unit: &str) -> Result<(), ParamError> {
    if v.is_finite() && (min..=max).contains(&v) {
        Ok(())
    } else {
        let unit = if unit.is_empty() {
            String::new()
        } else {
            format!(" {unit}")
        };
        Err(ParamError::new(
            field,
            v,
            format!(
                "must be a finite number between {} and {}{unit}",
                number(min),
                number(max)
            ),
        ))
    }
}

/// A bound as a reader writes it: `0.05`, `1e-5`, `1e13`.
fn number(x: f64) -> String {
    if x == 0.0 || (1e-3..1e5).contains(&x.abs()) {
        format!("{x}")
    } else {
        format!("{x:e}")
    }
}

/// A count `v` must be in `[min, max]`.
pub(crate) fn count(field: &str, v: u64, min: u64, max: u64) -> Result<(), ParamError> {
    if (min..=max).contains(&v) {
        Ok(())
    } else {
        Err(ParamError::new(
            field,
            v,
            format!("must be a whole number between {min} and {max}"),
        ))
    }
}

/// Deserializes a fixed-size array that refuses more (or fewer) elements than it holds: a fifth
/// `[[physics.wheels]]` or a fourth `feedback_gain` is an error, not silently dropped input.
pub(crate) fn exact<'de, D, T, const N: usize>(d: D) -> Result<[T; N], D::Error>
where
    D: Deserializer<'de>,
    T: Deserialize<'de>,
{
    let v: Vec<T> = Vec::deserialize(d)?;
    let n = v.len();
    v.try_into().map_err(|_| {
        serde::de::Error::custom(format!(
            "expected exactly {N} elements, found {n}: every element must be one that is used"
        ))
    })
}

/// [`exact`] for each element of a list of fixed-size arrays (`waypoints = [[x, y, θ], …]`).
pub(crate) fn exact_each<'de, D, T, const N: usize>(d: D) -> Result<Vec<[T; N]>, D::Error>
where
    D: Deserializer<'de>,
    T: Deserialize<'de>,
{
    let v: Vec<Vec<T>> = Vec::deserialize(d)?;
    v.into_iter()
        .enumerate()
        .map(|(i, e)| {
            let n = e.len();
            e.try_into().map_err(|_| {
                serde::de::Error::custom(format!(
                    "element {i}: expected exactly {N} numbers, found {n}"
                ))
            })
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn range_refuses_non_finite_and_both_sides() {
        assert!(range("x", 1.0, 0.5, 2.0, "m").is_ok());
        for v in [
            f64::NAN,
            f64::INFINITY,
            -f64::INFINITY,
            0.49,
            2.01,
            1e-300,
            1e300,
        ] {
            let e = range("x", v, 0.5, 2.0, "m").unwrap_err();
            assert_eq!(e.field, "x");
            assert_eq!(e.value, format!("{v:?}"));
            assert!(e.reason.ends_with("between 0.5 and 2 m"), "{e}");
        }
        assert!(count("n", 0, 1, 4).is_err() && count("n", 5, 1, 4).is_err());
        assert!(count("n", 4, 1, 4).is_ok());
        let e = range("dt", 1e-300, 1e-5, 1e-2, "s").unwrap_err();
        assert_eq!(
            e.to_string(),
            "`dt` = 1e-300: must be a finite number between 1e-5 and 0.01 s"
        );
    }

    #[derive(Debug, Deserialize)]
    struct Three {
        #[serde(deserialize_with = "exact")]
        v: [f64; 3],
    }

    #[test]
    fn exact_refuses_extra_and_missing_elements() {
        assert_eq!(
            toml::from_str::<Three>("v = [1, 2, 3]").unwrap().v,
            [1.0, 2.0, 3.0]
        );
        let e = toml::from_str::<Three>("v = [1.0, 2.0, 3.0, 4.0]").unwrap_err();
        assert!(e.to_string().contains("exactly 3 elements, found 4"), "{e}");
        assert!(toml::from_str::<Three>("v = [1.0, 2.0]").is_err());
    }
}
