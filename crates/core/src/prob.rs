//! Probability rows, checked one way for every table (AMM parameters, task factors, tabular
//! POMDPs, the robot's human model and communication, beliefs): every entry finite and not
//! negative, every row summing to 1 within [`ROW_SUM_TOL`]. Callers name the table and the
//! row (a flat index, a multi-index, a factor's state and action); the wording of the two
//! faults is this module's.
use crate::error::CoreError;

/// How far from 1 a probability row's sum may be (float rounding of tables written by hand
/// or normalised in another precision), the one tolerance of adacorl's row sums.
pub const ROW_SUM_TOL: f64 = 1e-6;

/// Whether `p` may be a probability: finite and >= 0.
#[inline]
pub fn is_probability(p: f64) -> bool {
    p.is_finite() && p >= 0.0
}

/// Whether a row summing to `sum` sums to 1.
#[inline]
pub fn sums_to_one(sum: f64) -> bool {
    (sum - 1.0).abs() <= ROW_SUM_TOL
}

/// Which error class a fault is: a model's table or data (a belief).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Kind {
    Model,
    Data,
}

fn error(kind: Kind, name: &str, message: String) -> CoreError {
    match kind {
        Kind::Model => CoreError::model(name, message),
        Kind::Data => CoreError::data(name, message),
    }
}

/// `name: {entry} is {p}; probabilities must be finite and >= 0`.
pub fn bad_entry(kind: Kind, name: &str, entry: &str, p: f64) -> CoreError {
    error(
        kind,
        name,
        format!("{entry} is {p}; probabilities must be finite and >= 0"),
    )
}

/// `name: {row} sums to {sum}, not 1 (tolerance 1e-6)` (`row` empty: a distribution).
pub fn bad_sum(kind: Kind, name: &str, row: &str, sum: f64) -> CoreError {
    let row = if row.is_empty() {
        String::new()
    } else {
        format!("{row} ")
    };
    error(
        kind,
        name,
        format!("{row}sums to {sum:.9}, not 1 (tolerance {ROW_SUM_TOL:e})"),
    )
}

/// Check rows of `width` entries, one after the other in `v`: the first entry that is no
/// probability (named `entry {i}`, its flat index), else the first row whose sum is not 1
/// (named by `row(r)`).
pub fn check_rows(
    kind: Kind,
    name: &str,
    v: &[f64],
    width: usize,
    row: impl Fn(usize) -> String,
) -> Result<(), CoreError> {
    if let Some(i) = v.iter().position(|&p| !is_probability(p)) {
        return Err(bad_entry(kind, name, &format!("entry {i}"), v[i]));
    }
    for (r, chunk) in v.chunks(width.max(1)).enumerate() {
        let sum: f64 = chunk.iter().sum();
        if !sums_to_one(sum) {
            return Err(bad_sum(kind, name, &row(r), sum));
        }
    }
    Ok(())
}

/// Check one distribution (a single row).
pub fn check_distribution(kind: Kind, name: &str, v: &[f64]) -> Result<(), CoreError> {
    check_rows(kind, name, v, v.len(), |_| String::new())
}

/// The row-major multi-index of row `r` of a table of `shape` (rows along its last axis),
/// as `[1, 0, 2]`.
pub fn row_index(r: usize, shape: &[usize]) -> String {
    let mut idx = Vec::with_capacity(shape.len().saturating_sub(1));
    let mut rest = r;
    for &d in shape[..shape.len().saturating_sub(1)].iter().rev() {
        idx.push(rest % d.max(1));
        rest /= d.max(1);
    }
    idx.reverse();
    format!("{idx:?}")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn entries_and_sums_are_checked_with_one_tolerance() {
        let ok = [0.5, 0.5, 1.0 - 0.5e-6, 0.5e-6];
        assert!(check_rows(Kind::Model, "T", &ok, 2, |r| format!("row {r}")).is_ok());
        let off = [0.5, 0.5, 0.5, 0.5 + 2e-6];
        let e = check_rows(Kind::Model, "T", &off, 2, |r| format!("row {r}")).unwrap_err();
        assert_eq!(
            e.to_string(),
            "T: row 1 sums to 1.000002000, not 1 (tolerance 1e-6)"
        );
        assert!(matches!(e, CoreError::InvalidModel { .. }));
        for bad in [f64::NAN, f64::INFINITY, -0.1] {
            let v = [0.5, bad];
            let e = check_rows(Kind::Data, "probs", &v, 2, |_| String::new()).unwrap_err();
            assert_eq!(
                e.to_string(),
                format!("probs: entry 1 is {bad}; probabilities must be finite and >= 0")
            );
            assert!(matches!(e, CoreError::InvalidData { .. }));
        }
        let e = check_distribution(Kind::Model, "b0", &[0.3, 0.3]).unwrap_err();
        assert_eq!(
            e.to_string(),
            "b0: sums to 0.600000000, not 1 (tolerance 1e-6)"
        );
        assert!(check_distribution(Kind::Model, "b0", &[1.0]).is_ok());
    }

    #[test]
    fn rows_are_named_by_their_multi_index() {
        assert_eq!(row_index(0, &[2, 3, 4]), "[0, 0]");
        assert_eq!(row_index(5, &[2, 3, 4]), "[1, 2]");
        assert_eq!(row_index(0, &[4]), "[]");
    }
}
