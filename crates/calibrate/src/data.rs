//! The measured trace: a CSV file's time column and the data columns a fit
//! compares, checked before anything runs.

use crate::{Error, Result};
use std::path::Path;

/// A measured trace: the times (µs, increasing) and the named columns.
#[derive(Clone, Debug, PartialEq)]
pub struct Trace {
    /// The time column's name.
    pub time_column: String,
    /// Times, µs, strictly increasing.
    pub t_us: Vec<f64>,
    /// Every other column (name, values), in the file's order; a column
    /// that is not all numbers is kept as `None` and refused only if a
    /// signal names it.
    pub columns: Vec<(String, Option<Vec<f64>>)>,
}

impl Trace {
    /// Reads `path` (a header row, then one row per time).
    ///
    /// # Errors
    ///
    /// [`Error::Data`] for a file that cannot be read, a missing time
    /// column, a time that is not a finite number, times not increasing,
    /// fewer than two rows.
    pub fn read(path: &Path, time_column: &str) -> Result<Trace> {
        let bad = |message: String| Error::Data {
            path: path.display().to_string(),
            message,
        };
        let mut reader = csv::ReaderBuilder::new()
            .trim(csv::Trim::All)
            .from_path(path)
            .map_err(|e| bad(e.to_string()))?;
        let header: Vec<String> = reader
            .headers()
            .map_err(|e| bad(e.to_string()))?
            .iter()
            .map(String::from)
            .collect();
        let rows: Vec<csv::StringRecord> = reader
            .records()
            .collect::<std::result::Result<_, _>>()
            .map_err(|e| bad(e.to_string()))?;
        Trace::from_rows(&header, &rows, time_column).map_err(bad)
    }

    /// A trace from a header and rows of text (what [`Trace::read`] reads).
    fn from_rows(
        header: &[String],
        rows: &[csv::StringRecord],
        time_column: &str,
    ) -> std::result::Result<Trace, String> {
        let Some(ti) = header.iter().position(|h| h == time_column) else {
            return Err(format!(
                "there is no time column `{time_column}`: the columns are {}",
                header.join(", ")
            ));
        };
        if rows.len() < 2 {
            return Err(format!("{} data rows: a trace needs at least 2", rows.len()));
        }
        let number = |row: usize, col: usize| -> Option<f64> {
            rows[row]
                .get(col)
                .and_then(|s| s.parse::<f64>().ok())
                .filter(|v| v.is_finite())
        };
        let mut t_us = Vec::with_capacity(rows.len());
        for r in 0..rows.len() {
            let Some(t) = number(r, ti) else {
                return Err(format!(
                    "`{time_column}` in data row {} is `{}`: times must be finite numbers (µs)",
                    r + 1,
                    rows[r].get(ti).unwrap_or("")
                ));
            };
            if let Some(&prev) = t_us.last()
                && !(t > prev)
            {
                return Err(format!(
                    "`{time_column}` is not increasing: {t} in data row {} follows {prev}",
                    r + 1
                ));
            }
            t_us.push(t);
        }
        let columns = header
            .iter()
            .enumerate()
            .filter(|&(c, _)| c != ti)
            .map(|(c, name)| {
                let values: Option<Vec<f64>> = (0..rows.len()).map(|r| number(r, c)).collect();
                (name.clone(), values)
            })
            .collect();
        Ok(Trace {
            time_column: time_column.to_string(),
            t_us,
            columns,
        })
    }

    /// The values of data column `name`.
    ///
    /// # Errors
    ///
    /// [`Error::Setting`] for a column the file does not have, or one
    /// with a value that is not a finite number.
    pub fn column(&self, name: &str) -> Result<&[f64]> {
        match self.columns.iter().find(|(n, _)| n == name) {
            Some((_, Some(v))) => Ok(v),
            Some((_, None)) => Err(Error::Setting {
                name: "signal".into(),
                value: name.into(),
                allowed: "a data column of finite numbers in every row (this one has an empty, NaN, infinite or \
                          non-numeric value)"
                    .into(),
            }),
            None => Err(Error::Setting {
                name: "signal".into(),
                value: name.into(),
                allowed: format!(
                    "a column of the data file: {}",
                    self.columns
                        .iter()
                        .map(|(n, _)| n.as_str())
                        .collect::<Vec<_>>()
                        .join(", ")
                ),
            }),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn trace(text: &str) -> std::result::Result<Trace, String> {
        let mut r = csv::ReaderBuilder::new()
            .trim(csv::Trim::All)
            .from_reader(text.as_bytes());
        let header: Vec<String> = r.headers().unwrap().iter().map(String::from).collect();
        let rows: Vec<csv::StringRecord> = r.records().map(|x| x.unwrap()).collect();
        Trace::from_rows(&header, &rows, "t_us")
    }

    #[test]
    fn a_trace_reads_its_columns_and_refuses_bad_times() {
        let t = trace("t_us,f\n0,1.5\n1,2\n2.5,nan\n").unwrap();
        assert_eq!(t.t_us, [0.0, 1.0, 2.5]);
        assert!(t.column("f").is_err(), "a NaN value is refused when the column is used");
        assert!(t.column("g").unwrap_err().to_string().contains("f"));
        let e = trace("time,f\n0,1\n1,2\n").unwrap_err();
        assert!(e.contains("no time column `t_us`") && e.contains("time, f"), "{e}");
        let e = trace("t_us,f\n0,1\n0,2\n").unwrap_err();
        assert!(e.contains("not increasing"), "{e}");
        let e = trace("t_us,f\n0,1\nx,2\n").unwrap_err();
        assert!(e.contains("data row 2 is `x`"), "{e}");
        assert!(trace("t_us,f\n0,1\n").unwrap_err().contains("at least 2"));
    }
}
