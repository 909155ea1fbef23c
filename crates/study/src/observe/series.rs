//! `SeriesRecorder`: time series of chosen grains and contacts (every K-th
//! step, or RK45's dense-output samples) to a CSV file or a table in memory.

use super::energy::EnergyProbe;
use crate::{Error, Result, SeriesSpec};
use hertzchain_core::Chain;
use hertzchain_integrate::{Flow, Observer, StepView};
use std::fs::File;
use std::io::BufWriter;
use std::path::PathBuf;

/// Records a time series of chosen grains and contacts, to a CSV file or
/// in memory ([`SeriesTable`]): `t_us`, then
/// per grain g `u_mm_g`, `v_mm_per_us_g`, `ke_j_g`, `f_net_kn_g` (net force,
/// positive towards grain N), per contact j (0 = left end, j = grains j and
/// j + 1, N = right end) `delta_mm_cj`, `rate_mm_per_us_cj`, `force_kn_cj`
/// (the force as applied, branch factor included) and `mode_cj`
/// (0 open, 1 loading, 2 unloading, 3 sliding, [`hertzchain_integrate::ContactMode::code`]), per
/// sensor grain I `sensor_kn_gI` (the mean of the forces of its two
/// contacts I − 1 and I, as a gauge inside a bead reads them; an absent
/// end contact counts as 0), and
/// with energy `ke_total_j`, `pe_j`, `e_total_j` and the ledger's
/// `work_in_j`, `dissipated_omega_j`, `dissipated_dashpot_j`,
/// `dissipated_drag_j` ([`EnergyProbe`]; on an adaptive integrator's samples,
/// as of the last step's end).
///
/// Rows are every `every`-th step of a fixed-step integrator, or, when
/// `sampled`, the uniform samples an adaptive integrator hands over
/// ([`StepView::sample`]). File rows are written through a buffer: a run that
/// stops early (an error, an interrupt) still leaves every row up to its
/// last complete one once the recorder is finished or dropped.
#[derive(Debug)]
pub struct SeriesRecorder {
    path: Option<PathBuf>,
    writer: Option<csv::Writer<BufWriter<File>>>,
    table: Option<SeriesTable>,
    every: u64,
    sampled: bool,
    grains: Vec<usize>,
    contacts: Vec<usize>,
    sensors: Vec<usize>,
    /// The sample times asked of an adaptive integrator (`SeriesSpec::times`).
    times: Vec<f64>,
    mass_mg: Vec<f64>,
    energy: bool,
    ledger: Option<EnergyProbe>,
    error: Option<String>,
    row: Vec<f64>,
    text: Vec<String>,
    rows: u64,
}

/// A time series kept in memory: the columns of [`SeriesRecorder`]'s CSV,
/// row by row (`SeriesSpec::path = None`; [`crate::RunOutcome::series`]).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct SeriesTable {
    /// Column names, as in the CSV header.
    pub columns: Vec<String>,
    /// The values, row-major: row r, column c at `r * columns.len() + c`.
    pub values: Vec<f64>,
}

impl SeriesTable {
    /// Number of rows.
    pub fn rows(&self) -> usize {
        self.values.len().checked_div(self.columns.len()).unwrap_or(0)
    }

    /// The column called `name`, if there is one.
    pub fn column(&self, name: &str) -> Option<Vec<f64>> {
        let c = self.columns.iter().position(|x| x == name)?;
        Some(
            self.values
                .iter()
                .skip(c)
                .step_by(self.columns.len())
                .copied()
                .collect(),
        )
    }
}

impl SeriesRecorder {
    /// A recorder of `spec` for `chain`: to the CSV file `spec.path`, or in
    /// memory without one.
    pub fn create(spec: &SeriesSpec, chain: &Chain, energy: bool) -> Result<Self> {
        let n = chain.len();
        if spec.every == 0 {
            return Err(Error::InvalidSetting {
                name: "every".into(),
                value: "0".into(),
                allowed: "write a row every K ≥ 1 steps".into(),
            });
        }
        for &g in &spec.grains {
            if g == 0 || g > n {
                return Err(Error::InvalidSetting {
                    name: "grains-out".into(),
                    value: g.to_string(),
                    allowed: format!("grains are numbered 1…{n}"),
                });
            }
        }
        for &g in &spec.sensors {
            if g == 0 || g > n {
                return Err(Error::InvalidSetting {
                    name: "sensors".into(),
                    value: g.to_string(),
                    allowed: format!("sensor grains are numbered 1…{n}"),
                });
            }
        }
        if !spec.times.windows(2).all(|w| w[0] < w[1]) || spec.times.iter().any(|t| !t.is_finite()) {
            return Err(Error::InvalidSetting {
                name: "times".into(),
                value: format!("{} times", spec.times.len()),
                allowed: "finite sample times in increasing order".into(),
            });
        }
        for &c in &spec.contacts {
            if c > n {
                return Err(Error::InvalidSetting {
                    name: "contacts-out".into(),
                    value: c.to_string(),
                    allowed: format!("contacts are numbered 0…{n} (0 the left end, {n} the right end)"),
                });
            }
        }
        let mut header = vec!["t_us".to_string()];
        for g in &spec.grains {
            for col in ["u_mm", "v_mm_per_us", "ke_j", "f_net_kn"] {
                header.push(format!("{col}_g{g}"));
            }
        }
        for c in &spec.contacts {
            for col in ["delta_mm", "rate_mm_per_us", "force_kn", "mode"] {
                header.push(format!("{col}_c{c}"));
            }
        }
        for g in &spec.sensors {
            header.push(format!("sensor_kn_g{g}"));
        }
        if energy {
            header.extend(
                [
                    "ke_total_j",
                    "pe_j",
                    "e_total_j",
                    "work_in_j",
                    "dissipated_omega_j",
                    "dissipated_dashpot_j",
                    "dissipated_drag_j",
                ]
                .map(String::from),
            );
        }
        let (writer, table) = match &spec.path {
            Some(path) => {
                let out_err = |e: &dyn std::fmt::Display| Error::Output {
                    path: path.to_path_buf(),
                    message: e.to_string(),
                };
                let file = File::create(path).map_err(|e| out_err(&e))?;
                let mut writer = csv::Writer::from_writer(BufWriter::new(file));
                writer.write_record(&header).map_err(|e| out_err(&e))?;
                (Some(writer), None)
            }
            None => (
                None,
                Some(SeriesTable {
                    columns: header,
                    values: Vec::new(),
                }),
            ),
        };
        Ok(SeriesRecorder {
            path: spec.path.clone(),
            writer,
            table,
            every: spec.every,
            sampled: spec.sample_us.is_some() || !spec.times.is_empty(),
            grains: spec.grains.iter().map(|g| g - 1).collect(),
            contacts: spec.contacts.clone(),
            sensors: spec.sensors.clone(),
            times: spec.times.clone(),
            mass_mg: chain.mass_mg().to_vec(),
            energy,
            ledger: energy.then(|| EnergyProbe::new(chain)),
            error: None,
            row: Vec::new(),
            text: Vec::new(),
            rows: 0,
        })
    }

    /// Rows recorded so far.
    pub fn rows(&self) -> u64 {
        self.rows
    }

    /// Flushes the file, or hands over the table kept in memory; reports
    /// the first write error, if any.
    pub fn finish(mut self) -> Result<Option<SeriesTable>> {
        let path = self.path.clone().unwrap_or_default();
        if let Some(e) = self.error.take() {
            return Err(Error::Output { path, message: e });
        }
        if let Some(w) = &mut self.writer {
            w.flush().map_err(|e| Error::Output {
                path,
                message: e.to_string(),
            })?;
        }
        Ok(self.table.take())
    }
}

impl Observer for SeriesRecorder {
    fn observe(&mut self, s: &StepView<'_>) -> Flow {
        if let Some(l) = &mut self.ledger {
            l.observe(s);
        }
        let due = if self.sampled {
            s.sample
        } else {
            !s.substep && s.step.is_multiple_of(self.every)
        };
        if !due || self.error.is_some() {
            return Flow::Continue;
        }
        self.row.clear();
        self.row.push(s.t_us);
        for &i in &self.grains {
            let v = s.velocity_mm_per_us(i);
            self.row.push(s.displacement_mm(i));
            self.row.push(v);
            self.row.push(0.5 * self.mass_mg[i] * v * v);
            self.row.push(s.net_force_kn(i));
        }
        for &c in &self.contacts {
            self.row.push(s.overlap_mm(c));
            self.row.push(s.overlap_rate(c));
            self.row.push(s.contact_force_kn(c));
            self.row.push(f64::from(s.contact_mode(c).code()));
        }
        for &g in &self.sensors {
            self.row.push(0.5 * (s.contact_force_kn(g - 1) + s.contact_force_kn(g)));
        }
        if self.energy {
            let ke = s.kinetic_energy_j(&self.mass_mg);
            let pe = s.potential_energy_j() + s.body_potential_j(&self.mass_mg);
            self.row.extend([ke, pe, ke + pe]);
            if let Some(l) = &self.ledger {
                let l = l.ledger;
                self.row.extend([
                    l.work_in_j,
                    l.dissipated_omega_j,
                    l.dissipated_dashpot_j,
                    l.dissipated_drag_j,
                ]);
            }
        }
        if let Some(t) = &mut self.table {
            t.values.extend_from_slice(&self.row);
        }
        if let Some(w) = &mut self.writer {
            self.text.clear();
            self.text.extend(self.row.iter().map(|&v| csv_number(v)));
            if let Err(e) = w.write_record(&self.text) {
                self.error = Some(e.to_string());
            }
        }
        self.rows += 1;
        // A recorder never has "everything it needs": it never ends a run.
        Flow::Continue
    }
    fn sample_times(&self) -> &[f64] {
        &self.times
    }
}

/// The shortest text that reads back as `v`: an integer (a mode code, a
/// zero) as an integer, others as Rust's round-trip form, in exponent
/// notation where that is shorter (1e-300, not 300 zeros).
fn csv_number(v: f64) -> String {
    if v == v.trunc() && v.abs() < 1e16 {
        format!("{v}")
    } else {
        format!("{v:?}")
    }
}

#[cfg(test)]
mod tests {
    use super::csv_number;

    #[test]
    fn csv_numbers_read_back_exactly_and_stay_short() {
        for v in [
            0.0,
            1.0,
            -2.0,
            0.1,
            0.49653658660590805,
            6.6131e-300,
            -1.8e-200,
            2.5e20,
            1e-5,
            123456.789,
        ] {
            let t = csv_number(v);
            assert_eq!(t.parse::<f64>().unwrap(), v, "{t}");
            assert!(t.len() <= 24, "{t}");
        }
        assert_eq!(csv_number(3.0), "3");
    }
}
