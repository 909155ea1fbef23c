//! What a fit compares: a data column against a series column, each
//! signal weighted, optionally with an amplitude scale of its own.

use crate::{Error, Result};

/// One compared signal.
#[derive(Clone, Debug, PartialEq)]
pub struct Signal {
    /// The data file's column.
    pub data_column: String,
    /// The series column it is compared with (`force_kn_c12`,
    /// `v_mm_per_us_g20`, `sensor_kn_g10`, …).
    pub series_column: String,
    /// Weight of its residuals; `None`: 1 / RMS of its data (each signal
    /// counts alike whatever its unit).
    pub weight: Option<f64>,
    /// Bounds of a fitted amplitude factor (a gauge whose calibration is
    /// uncertain: the simulated signal × s is compared); `None`: 1.
    pub scale: Option<(f64, f64)>,
}

/// Where a series column's value comes from.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Source {
    /// A per-grain column of grain g (1…N).
    Grain(usize),
    /// A per-contact column of contact c (0…N).
    Contact(usize),
    /// A sensor grain's column.
    Sensor(usize),
}

/// Per-grain series columns, and whether each is a rate (zero for a chain
/// at rest before the impact).
const GRAIN: [(&str, bool); 4] = [
    ("u_mm", false),
    ("v_mm_per_us", true),
    ("ke_j", true),
    ("f_net_kn", false),
];
/// Per-contact series columns (the mode is a code, not a signal).
const CONTACT: [(&str, bool); 3] = [("delta_mm", false), ("rate_mm_per_us", true), ("force_kn", false)];

/// The source of series column `name` in a chain of `n` grains, and
/// whether it is a rate (zero before the impact).
pub(crate) fn source(name: &str, n: usize) -> Result<(Source, bool)> {
    let bad = |allowed: String| Error::Setting {
        name: "signal".into(),
        value: name.into(),
        allowed,
    };
    let list = || {
        let g: Vec<String> = GRAIN.iter().map(|(c, _)| format!("{c}_gI")).collect();
        let c: Vec<String> = CONTACT.iter().map(|(c, _)| format!("{c}_cJ")).collect();
        format!(
            "a series column: {}, {} or sensor_kn_gI (grains I = 1…{n}, contacts J = 0…{n})",
            g.join(", "),
            c.join(", ")
        )
    };
    let (stem, index) = name.rsplit_once('_').ok_or_else(|| bad(list()))?;
    let number = |s: &str| s.parse::<usize>().ok();
    if let Some(g) = index.strip_prefix('g').and_then(number) {
        if !(1..=n).contains(&g) {
            return Err(bad(format!("grains are numbered 1…{n}")));
        }
        if stem == "sensor_kn" {
            return Ok((Source::Sensor(g), false));
        }
        if let Some(&(_, rate)) = GRAIN.iter().find(|(c, _)| *c == stem) {
            return Ok((Source::Grain(g), rate));
        }
    } else if let Some(c) = index.strip_prefix('c').and_then(number) {
        if c > n {
            return Err(bad(format!(
                "contacts are numbered 0…{n} (0 the left end, {n} the right end)"
            )));
        }
        if let Some(&(_, rate)) = CONTACT.iter().find(|(s, _)| *s == stem) {
            return Ok((Source::Contact(c), rate));
        }
    }
    Err(bad(list()))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn series_columns_name_their_grain_or_contact() {
        assert_eq!(source("force_kn_c12", 20).unwrap(), (Source::Contact(12), false));
        assert_eq!(source("v_mm_per_us_g20", 20).unwrap(), (Source::Grain(20), true));
        assert_eq!(source("sensor_kn_g10", 20).unwrap(), (Source::Sensor(10), false));
        assert_eq!(source("delta_mm_c0", 20).unwrap(), (Source::Contact(0), false));
        for (bad, says) in [
            ("force_kn_c21", "0…20"),
            ("v_mm_per_us_g0", "1…20"),
            ("mode_c3", "a series column"),
            ("speed", "a series column"),
            ("force_kn_gx", "a series column"),
        ] {
            let e = source(bad, 20).unwrap_err().to_string();
            assert!(e.contains(bad) && e.contains(says), "{bad}: {e}");
        }
    }
}
