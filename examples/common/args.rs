//! Command-line values for the examples: a value that does not parse is an error naming the
//! argument and the value, which `main` returns (exit status 1, no panic). Each example uses
//! the helpers it needs.
#![allow(dead_code)]

use std::fmt::Display;
use std::str::FromStr;

use anyhow::{anyhow, Result};

/// `value` parsed as a `T`, or an error naming `arg` (the argument as given) and the value.
pub fn parse<T>(arg: &str, value: &str) -> Result<T>
where
    T: FromStr,
    T::Err: Display,
{
    value
        .parse()
        .map_err(|e| anyhow!("argument `{arg}`: `{value}` is not a valid value ({e})"))
}

/// The value after the flag `flag` (`--row 3`), parsed; `None` when the flag is absent, an error
/// when it has no value or one that does not parse.
pub fn flag_value<T>(args: &[String], flag: &str) -> Result<Option<T>>
where
    T: FromStr,
    T::Err: Display,
{
    match args.iter().position(|a| a == flag) {
        None => Ok(None),
        Some(i) => match args.get(i + 1) {
            None => Err(anyhow!("argument `{flag}` needs a value")),
            Some(v) => parse(flag, v).map(Some),
        },
    }
}

/// Positional argument `i` parsed, `default` when it is absent.
pub fn positional<T>(args: &[String], i: usize, what: &str, default: T) -> Result<T>
where
    T: FromStr,
    T::Err: Display,
{
    match args.get(i) {
        None => Ok(default),
        Some(v) => parse(what, v),
    }
}
