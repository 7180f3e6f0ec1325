//! Sparse tables in CSR form (row pointers, column indices, values, as scipy writes them),
//! read into per-row `(column, value)` lists for [`TabularPomdp::from_sparse`]
//! (super::TabularPomdp::from_sparse). Only the layout is checked here; the rows'
//! probabilities are checked by the table that receives them.

use crate::error::{CoreError, Result};

/// A CSR matrix as three borrowed arrays.
#[derive(Debug, Clone, Copy)]
pub struct Csr<'a> {
    pub indptr: &'a [i64],
    pub indices: &'a [i64],
    pub data: &'a [f64],
}

impl Csr<'_> {
    /// The `rows` rows, `(column, value)` each; `name` for errors. Refuses pointers that do
    /// not give `rows` rows, decrease, or run past the values, and negative columns.
    pub fn rows(&self, name: &str, rows: usize) -> Result<Vec<Vec<(u64, f64)>>> {
        let Csr {
            indptr,
            indices,
            data,
        } = *self;
        if indptr.len() != rows + 1 || indices.len() != data.len() {
            return Err(CoreError::model(
                name,
                format!(
                    "sparse table with {} row pointers, {} indices and {} values does not have {rows} rows",
                    indptr.len(),
                    indices.len(),
                    data.len()
                ),
            ));
        }
        let mut out = Vec::with_capacity(rows);
        for r in 0..rows {
            let bounds = (usize::try_from(indptr[r]), usize::try_from(indptr[r + 1]));
            let (Ok(a), Ok(b)) = bounds else {
                return Err(CoreError::model(
                    name,
                    format!("row pointers are not monotone at row {r}"),
                ));
            };
            if b < a || b > data.len() {
                return Err(CoreError::model(
                    name,
                    format!("row pointers are not monotone at row {r}"),
                ));
            }
            let mut row = Vec::with_capacity(b - a);
            for k in a..b {
                let Ok(col) = u64::try_from(indices[k]) else {
                    return Err(CoreError::model(
                        name,
                        format!("row {r} has column {}", indices[k]),
                    ));
                };
                row.push((col, data[k]));
            }
            out.push(row);
        }
        Ok(out)
    }
}

/// The number of rows `s * A + a` of a `(S * A, ...)` table, refused when it overflows.
pub fn state_action_rows(name: &str, num_states: usize, num_actions: usize) -> Result<usize> {
    num_states.checked_mul(num_actions).ok_or_else(|| {
        CoreError::model(
            name,
            format!("{num_states} states x {num_actions} actions overflow"),
        )
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rows_are_read_and_bad_layouts_named() {
        let m = Csr {
            indptr: &[0, 2, 2, 3],
            indices: &[0, 2, 1],
            data: &[0.5, 0.5, 1.0],
        };
        assert_eq!(
            m.rows("T", 3).unwrap(),
            vec![vec![(0, 0.5), (2, 0.5)], vec![], vec![(1, 1.0)]]
        );
        let e = m.rows("T", 2).unwrap_err().to_string();
        assert!(e.starts_with("T: sparse table with 4 row pointers"), "{e}");
        let down = Csr {
            indptr: &[0, 2, 1, 3],
            ..m
        };
        let e = down.rows("O", 3).unwrap_err().to_string();
        assert_eq!(e, "O: row pointers are not monotone at row 1");
        let past = Csr {
            indptr: &[0, 2, 2, 4],
            ..m
        };
        assert!(past.rows("O", 3).unwrap_err().to_string().contains("row 2"));
        let negative = Csr {
            indptr: &[-1, 2, 2, 3],
            ..m
        };
        assert!(negative
            .rows("O", 3)
            .unwrap_err()
            .to_string()
            .contains("row 0"));
        let col = Csr {
            indices: &[0, -2, 1],
            ..m
        };
        assert_eq!(
            col.rows("T", 3).unwrap_err().to_string(),
            "T: row 0 has column -2"
        );
        assert_eq!(
            state_action_rows("T", usize::MAX, 2)
                .unwrap_err()
                .to_string(),
            format!("T: {} states x 2 actions overflow", usize::MAX)
        );
        assert_eq!(state_action_rows("T", 3, 2).unwrap(), 6);
    }
}
