use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

use hertzchain_contact::ContactTable;
use hertzchain_core::Chain;
use hertzchain_integrate::{Flow, Observer, StepView};

use crate::peak::{FirstMax, Peak, Sample};
use crate::{Error, Result};

/// Maxima below this fraction of the input scale are noise, not peaks.
pub const NOISE_FRACTION: f64 = 1e-9;

/// First-peak finders for T_out, F_in and F_out.
#[derive(Clone, Debug)]
pub struct RatioProbe {
    last: usize,
    mass_last_mg: f64,
    c_in: usize,
    c_out: usize,
    k_in: f64,
    k_out: f64,
    ke: FirstMax,
    f_in: FirstMax,
    f_out: FirstMax,
    /// Input kinetic energy T_in, J.
    pub t_in_j: f64,
}

impl RatioProbe {
    /// Probes for `chain`: the last grain's kinetic energy, contact 1
    /// (grains 1–2) and contact N−1 (grains N−1 to N).
    pub fn new(chain: &Chain, table: &ContactTable) -> Result<Self> {
        let n = chain.len();
        if n < 2 {
            return Err(Error::TooFewForRatios { grains: n });
        }
        let t_in = chain.initial_kinetic_energy_j();
        let v0 = chain.velocity0().iter().fold(0.0f64, |a, v| a.max(v.abs()));
        if !(t_in > 0.0 && v0 > 0.0) {
            return Err(Error::NoImpulse);
        }
        let (c_in, c_out) = (1, n - 1);
        let f_scale = table.binary(c_in, v0).expect("grains 1–2 touch").peak_force_kn();
        let m_last = chain.mass_mg()[n - 1];
        // Thresholds in the units of each signal: |v| for energy, δ for force.
        let v_thr = (2.0 * NOISE_FRACTION * t_in / m_last).sqrt();
        let d_thr = |k: f64| (NOISE_FRACTION * f_scale / k).powf(2.0 / 3.0);
        Ok(RatioProbe {
            last: n - 1,
            mass_last_mg: m_last,
            c_in,
            c_out,
            k_in: table.k[c_in],
            k_out: table.k[c_out],
            ke: FirstMax::new(v_thr),
            f_in: FirstMax::new(d_thr(table.k[c_in])),
            f_out: FirstMax::new(d_thr(table.k[c_out])),
            t_in_j: t_in,
        })
    }
    /// Whether all three peaks are known.
    pub fn done(&self) -> bool {
        self.ke.done() && self.f_in.done() && self.f_out.done()
    }
    /// First peak of the last grain's kinetic energy: (time µs, T_out J).
    pub fn t_out(&self) -> Option<Peak> {
        self.ke.peak().map(|p| Peak {
            t_us: p.t_us,
            value: 0.5 * self.mass_last_mg * p.value * p.value,
        })
    }
    /// First peak of the contact force between grains 1 and 2, kN.
    pub fn f_in(&self) -> Option<Peak> {
        self.f_in.peak().map(|p| force_peak(self.k_in, p))
    }
    /// First peak of the contact force between grains N−1 and N, kN.
    pub fn f_out(&self) -> Option<Peak> {
        self.f_out.peak().map(|p| force_peak(self.k_out, p))
    }
    /// T_N = T_out / T_in.
    pub fn t_n(&self) -> Option<f64> {
        self.t_out().map(|p| p.value / self.t_in_j)
    }
    /// F_N = F_out / F_in.
    pub fn f_n(&self) -> Option<f64> {
        Some(self.f_out()?.value / self.f_in()?.value)
    }
}

fn force_peak(k: f64, p: Peak) -> Peak {
    Peak {
        t_us: p.t_us,
        value: k * p.value * p.value.sqrt(),
    }
}

impl RatioProbe {
    /// Feeds one state: time, the last grain's velocity and acceleration,
    /// and the overlap and overlap rate of contacts 1 and N − 1 (what
    /// [`Observer::observe`] reads from a [`StepView`]). Returns whether all
    /// three peaks are known.
    #[allow(clippy::too_many_arguments)]
    #[inline]
    pub fn push(&mut self, t: f64, v_last: f64, a_last: f64, d_in: f64, r_in: f64, d_out: f64, r_out: f64) -> bool {
        if !self.ke.done() {
            self.ke.push(Sample {
                t,
                y: v_last.abs(),
                dy: if v_last < 0.0 { -a_last } else { a_last },
            });
        }
        for (finder, y, dy) in [(&mut self.f_in, d_in, r_in), (&mut self.f_out, d_out, r_out)] {
            if !finder.done() {
                finder.push(Sample { t, y, dy });
            }
        }
        self.done()
    }

    /// The contacts whose overlaps the probe follows: (1, N − 1).
    pub fn contacts(&self) -> (usize, usize) {
        (self.c_in, self.c_out)
    }

    /// The grain (from 0) whose kinetic energy the probe follows: N − 1.
    pub fn last_grain(&self) -> usize {
        self.last
    }
}

impl Observer for RatioProbe {
    fn observe(&mut self, s: &StepView<'_>) -> Flow {
        let done = self.push(
            s.t_us,
            s.velocity_mm_per_us(self.last),
            s.acceleration(self.last),
            s.overlap_mm(self.c_in),
            s.overlap_rate(self.c_in),
            s.overlap_mm(self.c_out),
            s.overlap_rate(self.c_out),
        );
        if done { Flow::Stop } else { Flow::Continue }
    }
}

/// Energy bookkeeping: total energy now, its largest deviation from the
/// start, and what has been dissipated.
///
/// The stored energy counts each contact along its current branch: the Hertz
/// potential V while loading, (1 − ω) V while unloading (what it will give
/// back). So `dissipated = E₀ − KE − PE` is exact whenever contacts are open,
/// and at ω = 0 the deviation measures the integrator's energy error.
#[derive(Clone, Debug)]
pub struct EnergyProbe {
    mass_mg: Vec<f64>,
    /// Initial total energy, J.
    pub initial_j: f64,
    /// Total energy at the last state seen, J.
    pub current_j: f64,
    /// Largest |E − E₀| seen, J.
    pub max_deviation_j: f64,
}

impl EnergyProbe {
    /// A probe for `chain`.
    pub fn new(chain: &Chain) -> Self {
        let e0 = chain.initial_kinetic_energy_j();
        EnergyProbe {
            mass_mg: chain.mass_mg().to_vec(),
            initial_j: e0,
            current_j: e0,
            max_deviation_j: 0.0,
        }
    }
}

impl Observer for EnergyProbe {
    fn observe(&mut self, s: &StepView<'_>) -> Flow {
        let e = s.kinetic_energy_j(&self.mass_mg) + s.potential_energy_j();
        if s.step == 0 {
            self.initial_j = e;
        }
        self.current_j = e;
        self.max_deviation_j = self.max_deviation_j.max((e - self.initial_j).abs());
        Flow::Stop
    }
}

/// Writes a CSV time series of chosen grains every `every` steps:
/// `t_us`, then per grain g `u_mm_g`, `v_mm_per_us_g`, `ke_j_g`,
/// `f_net_kn_g` (net force, positive towards grain N), and with energy
/// `ke_total_j`, `pe_j`, `e_total_j`.
#[derive(Debug)]
pub struct SeriesRecorder {
    path: PathBuf,
    writer: csv::Writer<BufWriter<File>>,
    every: u64,
    grains: Vec<usize>,
    mass_mg: Vec<f64>,
    energy: bool,
    error: Option<String>,
    row: Vec<String>,
}

impl SeriesRecorder {
    /// A recorder writing to `path` for 1-based `grains`.
    pub fn create(path: &Path, every: u64, grains: &[usize], chain: &Chain, energy: bool) -> Result<Self> {
        let n = chain.len();
        if every == 0 {
            return Err(Error::InvalidSetting {
                name: "every".into(),
                value: "0".into(),
                allowed: "write a row every K ≥ 1 steps".into(),
            });
        }
        for &g in grains {
            if g == 0 || g > n {
                return Err(Error::InvalidSetting {
                    name: "grains-out".into(),
                    value: g.to_string(),
                    allowed: format!("grains are numbered 1…{n}"),
                });
            }
        }
        let out_err = |e: std::io::Error| Error::Output {
            path: path.to_path_buf(),
            message: e.to_string(),
        };
        let file = File::create(path).map_err(out_err)?;
        let mut writer = csv::Writer::from_writer(BufWriter::new(file));
        let mut header = vec!["t_us".to_string()];
        for g in grains {
            for col in ["u_mm", "v_mm_per_us", "ke_j", "f_net_kn"] {
                header.push(format!("{col}_g{g}"));
            }
        }
        if energy {
            header.extend(["ke_total_j", "pe_j", "e_total_j"].map(String::from));
        }
        writer.write_record(&header).map_err(|e| Error::Output {
            path: path.to_path_buf(),
            message: e.to_string(),
        })?;
        Ok(SeriesRecorder {
            path: path.to_path_buf(),
            writer,
            every,
            grains: grains.iter().map(|g| g - 1).collect(),
            mass_mg: chain.mass_mg().to_vec(),
            energy,
            error: None,
            row: Vec::new(),
        })
    }

    /// Flushes the file; reports the first write error, if any.
    pub fn finish(mut self) -> Result<()> {
        if let Some(e) = self.error.take() {
            return Err(Error::Output {
                path: self.path,
                message: e,
            });
        }
        self.writer.flush().map_err(|e| Error::Output {
            path: self.path.clone(),
            message: e.to_string(),
        })
    }
}

impl Observer for SeriesRecorder {
    fn observe(&mut self, s: &StepView<'_>) -> Flow {
        if s.substep || !s.step.is_multiple_of(self.every) || self.error.is_some() {
            return Flow::Stop;
        }
        self.row.clear();
        self.row.push(s.t_us.to_string());
        for &i in &self.grains {
            let v = s.velocity_mm_per_us(i);
            self.row.push(s.displacement_mm(i).to_string());
            self.row.push(v.to_string());
            self.row.push((0.5 * self.mass_mg[i] * v * v).to_string());
            self.row.push(s.net_force_kn(i).to_string());
        }
        if self.energy {
            let ke = s.kinetic_energy_j(&self.mass_mg);
            let pe = s.potential_energy_j();
            for x in [ke, pe, ke + pe] {
                self.row.push(x.to_string());
            }
        }
        if let Err(e) = self.writer.write_record(&self.row) {
            self.error = Some(e.to_string());
        }
        Flow::Stop
    }
}
