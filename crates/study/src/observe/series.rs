//! `SeriesRecorder`: time series of chosen grains and contacts (every K-th
//! step, or RK45's dense-output samples) to a CSV file or a table in memory.

use super::energy::EnergyProbe;
use crate::{Error, Result, SeriesSpec};
use hertzchain_core::{Chain, ChainSpec, End, Material};
use hertzchain_integrate::{Flow, Observer, StepView};
use serde::{Deserialize, Serialize};
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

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
        if let Some(path) = &spec.path
            && path.extension().is_some_and(|e| e.eq_ignore_ascii_case("json"))
        {
            return Err(Error::InvalidSetting {
                name: "series".into(),
                value: path.display().to_string(),
                allowed: "the series is a CSV file, and FILE.json beside it holds its geometry: name it FILE.csv"
                    .into(),
            });
        }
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

/// What a picture of a series needs besides its columns, written beside
/// every series file as `FILE.json` (`FILE.csv` → `FILE.json`): the grains'
/// radii, masses and materials as built (disorder applied), the gaps, the
/// ends, the centres at rest, what the series records, and the scene
/// itself. `hertzchain animate` draws the chain from it.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SeriesSidecar {
    /// [`SeriesSidecar::FORMAT`].
    pub format: String,
    /// The hertzchain version that wrote it.
    pub version: String,
    /// The series file's name (beside this file).
    pub series: String,
    /// The integrator's name.
    pub integrator: String,
    /// Grains N.
    pub grains: usize,
    /// Radius of each grain, mm.
    pub radius_mm: Vec<f64>,
    /// Mass of each grain, mg.
    pub mass_mg: Vec<f64>,
    /// Material of each grain.
    pub materials: Vec<Material>,
    /// Initial gap at each contact 0…N, mm (0 the left end, N the right).
    pub gap_mm: Vec<f64>,
    /// Each grain's centre at rest, mm from the left end's face (the left
    /// wall, or grain 1's left side at a free end); a grain's centre at time
    /// t is this plus its column `u_mm_g`.
    pub rest_centre_mm: Vec<f64>,
    /// The chain's length from the left end's face to the right end's, mm.
    pub length_mm: f64,
    /// The left end.
    pub left: End,
    /// The right end.
    pub right: End,
    /// Grains recorded (`u_mm_g…` columns), numbered from 1.
    pub grains_out: Vec<usize>,
    /// Contacts recorded, 0…N.
    pub contacts_out: Vec<usize>,
    /// Sensor grains recorded, numbered from 1.
    pub sensors: Vec<usize>,
    /// The scene, as run.
    pub scene: ChainSpec,
}

impl SeriesSidecar {
    /// The format tag of this layout.
    pub const FORMAT: &'static str = "hertzchain-series-1";

    /// The sidecar of a series of `spec` for `chain` (built from `scene`),
    /// run with the integrator called `integrator`.
    pub fn new(scene: &ChainSpec, chain: &Chain, spec: &SeriesSpec, integrator: &str) -> Self {
        let r = chain.radius_mm();
        let gap = chain.gap_mm();
        let mut centres: Vec<f64> = Vec::with_capacity(r.len());
        for i in 0..r.len() {
            centres.push(match i {
                0 => gap[0] + r[0],
                _ => centres[i - 1] + r[i - 1] + gap[i] + r[i],
            });
        }
        let length_mm = centres.last().copied().unwrap_or(0.0)
            + r.last().copied().unwrap_or(0.0)
            + gap.get(r.len()).copied().unwrap_or(0.0);
        SeriesSidecar {
            format: Self::FORMAT.into(),
            version: env!("CARGO_PKG_VERSION").into(),
            series: spec
                .path
                .as_ref()
                .and_then(|p| p.file_name())
                .map(|n| n.to_string_lossy().into_owned())
                .unwrap_or_default(),
            integrator: integrator.into(),
            grains: r.len(),
            radius_mm: r.to_vec(),
            mass_mg: chain.mass_mg().to_vec(),
            materials: chain.material().to_vec(),
            gap_mm: gap.to_vec(),
            rest_centre_mm: centres,
            length_mm,
            left: chain.left(),
            right: chain.right(),
            grains_out: spec.grains.clone(),
            contacts_out: spec.contacts.clone(),
            sensors: spec.sensors.clone(),
            scene: scene.clone(),
        }
    }

    /// Where the sidecar of the series file `series` lives: `FILE.json`
    /// beside `FILE.csv`.
    pub fn path_of(series: &Path) -> PathBuf {
        series.with_extension("json")
    }

    /// Writes the sidecar to `path`.
    pub fn write(&self, path: &Path) -> Result<()> {
        let text = serde_json::to_string_pretty(self).map_err(|e| Error::Output {
            path: path.to_path_buf(),
            message: e.to_string(),
        })?;
        std::fs::write(path, text + "\n").map_err(|e| Error::Output {
            path: path.to_path_buf(),
            message: e.to_string(),
        })
    }

    /// Reads the sidecar at `path`, checking its format and that its
    /// per-grain arrays agree with its grain count.
    pub fn load(path: &Path) -> Result<Self> {
        let bad = |message: String| Error::Input {
            path: path.to_path_buf(),
            message,
        };
        let text = std::fs::read_to_string(path).map_err(|e| bad(e.to_string()))?;
        let s: SeriesSidecar =
            serde_json::from_str(&text).map_err(|e| bad(format!("not a hertzchain series sidecar: {e}")))?;
        if s.format != Self::FORMAT {
            return Err(bad(format!(
                "format `{}`, expected `{}` (written by another version of hertzchain)",
                s.format,
                Self::FORMAT
            )));
        }
        let n = s.grains;
        if n == 0
            || s.radius_mm.len() != n
            || s.mass_mg.len() != n
            || s.rest_centre_mm.len() != n
            || s.gap_mm.len() != n + 1
            || s.radius_mm.iter().any(|r| !(r.is_finite() && *r > 0.0))
            || s.rest_centre_mm.iter().any(|x| !x.is_finite())
        {
            return Err(bad(format!(
                "its per-grain arrays do not match grains = {n} (radius_mm, mass_mg, rest_centre_mm: N positive \
                 finite values; gap_mm: N + 1)"
            )));
        }
        Ok(s)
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
