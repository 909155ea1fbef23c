//! Scene files (TOML): everything a chain and a run can be told.
//!
//! ```toml
//! omega = 0.05                    # restitutive loss ω (Eq. 5), default 0
//!
//! [chain]                         # kind = tapered | inverse | monodisperse | explicit
//! kind = "tapered"
//! grains = 20
//! taper = 0.1
//! radius_mm = 5.0                 # grain 1, default 5 mm
//!
//! [material]                      # grain material, default SiC
//! density_mg_per_mm3 = 3.2
//! d_coef_mm2_per_kn = 0.003266    # or youngs_modulus_gpa + poisson_ratio
//!
//! [materials.steel]               # named materials for explicit chains and walls
//! density_mg_per_mm3 = 7.8
//! youngs_modulus_gpa = 200.0
//! poisson_ratio = 0.3
//!
//! [left]                          # kind = wall | free; default a wall of the grain material
//! kind = "wall"
//! material = "steel"
//!
//! [right]
//! kind = "free"
//!
//! [contact]                       # F = k δ^n; default Hertz: n = 1.5, k = √R_eff / D
//! exponent = 1.5                  # 1 ≤ n ≤ 10 (1 linear spring, 2 cone)
//! stiffness_kn_per_mm_n = 2000.0  # optional: one k for every contact, kN/mm^n
//!
//! [disorder]                      # seeded: each radius (or mass) × a draw of mean 1
//! radius_rel = 0.05               # its standard deviation (or mass_rel)
//! distribution = "uniform"        # uniform (the default) | normal | lognormal
//! seed = 1
//! ensemble = 100                  # realisations, seeds S, S + 1, … (optional)
//!
//! [load]                          # precompression between the walls (optional):
//! force_kn = 0.01                 # every contact carries F0 at t = 0 …
//! # right_wall_displacement_mm = 0.002   # … or the right wall is pushed in by d
//!
//! [body_force]                    # gravity along the chain (optional): the column
//! acceleration_mm_per_us2 = 9.81e-9   # rests on the wall it points to (right for g > 0)
//!
//! [dissipation]                   # viscous losses (optional), with or without ω:
//! model = "viscous"               # dashpot γ dδ/dt, or "kuwabara-kono": γ δ^{1/2} dδ/dt
//! gamma = 0.05                    # kN·µs/mm (kuwabara-kono: kN·µs/mm^{3/2})
//! drag = 0.0                      # on-site drag −η v on every grain, kN·µs/mm
//!
//! [left.motion]                   # a moving wall (optional; left or right, the end a wall):
//! kind = "sine"                   # u = A sin(2π f t); or "ramp" (u = A t/T, then A), "pulse"
//! amplitude_mm = 1e-5             # (u = A sin²(π t/T), then 0), "table" (t_us, u_mm from (0, 0))
//! frequency_khz = 20.0            # sine only; duration_us: how long (ramp, pulse; optional for sine)
//!
//! [[force]]                       # a force on a grain (optional, repeatable), + towards grain N:
//! grain = 1                       # counted from 1
//! kind = "half-sine"              # F = A sin(π (t − t0)/T) on [t0, t0 + T]; or "step" (A on
//! amplitude_kn = 2.0              # [t0, t0 + T), T optional) or "table" (t_us, f_kn; 0 outside)
//! duration_us = 10.0
//! start_us = 0.0                  # t0, default 0
//!
//! [impulse]                       # velocity_mm_per_us (grain 1) or velocities_mm_per_us (all);
//!                                 # a loaded, weighed or driven chain without one starts at rest
//! velocity_mm_per_us = 0.01
//!
//! [run]
//! integrator = "verlet"           # verlet | rk45 (then rtol, atol)
//! dt_us = 0.001
//! t_end_us = 1000.0
//! until = "first-peaks"           # auto | first-peaks | t-end
//! max_steps = 100000000           # stop cleanly after this many steps
//! ```
//!
//! An explicit chain lists `radii_mm`, optionally `materials` (names, one per
//! grain; "sic" is predefined) and `gaps_mm` (one per contact that exists,
//! wall contacts included, from the left). A pattern chain repeats a unit:
//!
//! ```toml
//! [chain]
//! kind = "pattern"
//! unit = [{ radius_mm = 5.0 }, { radius_mm = 1.5, material = "steel" }]
//! repeat = 8                      # units
//! taper = 0.05                    # each unit (1 − q) × the one before; default 0
//! tail = [{ radius_mm = 2.0 }]    # optional grains after the last unit
//! ```
//!
//! With a drive, T_in of the ratios is the initial kinetic energy plus the
//! work the drive did by the end of the run (a force pulse that is over
//! before the first peaks counts whole); a chain driven from rest reports
//! no ratios. A sine wall drive runs to t_end under `until = "auto"` and
//! reports its transmission ([`crate::TransmissionProbe`]).
//!
//! Unknown keys are errors.

mod doc;
mod file;
mod locate;
mod run_def;

pub use doc::{Key, SceneDoc};
pub use run_def::RunDef;

use std::path::Path;

use hertzchain_core::ChainSpec;

use crate::{Error, Result};

use file::SceneFile;

/// A parsed scene: the chain and the run settings it names.
#[derive(Clone, Debug, PartialEq)]
pub struct Scene {
    /// The chain.
    pub chain: ChainSpec,
    /// Run settings from the file's `[run]` table.
    pub run: RunDef,
    /// `[disorder] ensemble = M`: run M realisations, seeds S, S + 1, …
    pub ensemble: Option<u32>,
}

impl Scene {
    /// Reads and parses a scene file.
    pub fn load(path: &Path) -> Result<Scene> {
        let text = std::fs::read_to_string(path).map_err(|e| Error::Scene {
            path: path.to_path_buf(),
            message: e.to_string(),
        })?;
        Scene::parse_text(&text).map_err(|message| Error::Scene {
            path: path.to_path_buf(),
            message,
        })
    }

    /// Parses scene text; the error ([`Error::InvalidScene`]) names the
    /// key, line and column.
    ///
    /// ```
    /// use hertzchain_study::{run, scene::Scene};
    ///
    /// let scene = Scene::parse(
    ///     "omega = 0.05\n[chain]\nkind = \"tapered\"\ngrains = 10\ntaper = 0.05\n[run]\nintegrator = \"rk45\"\n",
    /// )?;
    /// let out = run(&scene.chain, &scene.run.to_config(None, false)?)?;
    /// assert!(out.t_n.value.unwrap() > 0.0 && out.t_n.value.unwrap() < 1.0);
    /// // Unknown keys are errors that name the key and its line.
    /// let e = Scene::parse("omgea = 0.1\n[chain]\nkind = \"tapered\"\ngrains = 3\ntaper = 0.1\n").unwrap_err();
    /// assert!(e.to_string().contains("omgea") && e.to_string().contains("line 1"));
    /// # Ok::<(), hertzchain_study::Error>(())
    /// ```
    pub fn parse(text: &str) -> Result<Scene> {
        Scene::parse_text(text).map_err(|message| Error::InvalidScene { message })
    }

    fn parse_text(text: &str) -> std::result::Result<Scene, String> {
        let file: SceneFile = toml::from_str(text).map_err(|e| locate::message(text, &e))?;
        file.resolve()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Until;
    use hertzchain_core::End;

    #[test]
    fn minimal_scene_is_the_paper_chain() {
        let s = Scene::parse("[chain]\nkind = \"tapered\"\ngrains = 20\ntaper = 0.1\n").unwrap();
        assert_eq!(s.chain, ChainSpec::doney_sen_tapered(20, 0.1, 0.0));
    }

    #[test]
    fn explicit_scene_with_materials() {
        let s = Scene::parse(
            r#"
omega = 0.02
[chain]
kind = "explicit"
radii_mm = [5.0, 4.0, 3.0]
materials = ["sic", "steel", "sic"]
gaps_mm = [0.0, 0.1, 0.0]
[materials.steel]
density_mg_per_mm3 = 7.8
youngs_modulus_gpa = 200.0
poisson_ratio = 0.3
[left]
kind = "wall"
material = "steel"
[right]
kind = "free"
[impulse]
velocities_mm_per_us = [0.01, 0.0, -0.01]
[run]
dt_us = 0.002
until = "t-end"
"#,
        )
        .unwrap();
        let chain = s.chain.build().unwrap();
        assert_eq!(chain.len(), 3);
        assert_eq!(chain.right(), End::Free);
        assert!((chain.material()[1].density_mg_per_mm3 - 7.8).abs() < 1e-15);
        assert_eq!(chain.gap_mm(), &[0.0, 0.1, 0.0, 0.0]);
        assert_eq!(s.run.until, Some(Until::TEnd));
    }

    fn err(text: &str) -> String {
        Scene::parse(text).unwrap_err().to_string()
    }

    #[test]
    fn errors_name_the_problem() {
        let e = err("omgea = 0.1\n[chain]\nkind = \"tapered\"\ngrains = 3\ntaper = 0.1\n");
        assert!(e.contains("omgea") && e.contains("line 1"), "{e}");
        let e = err("[chain]\nkind = \"tapered\"\ngrains = 3\ntaper = 0.1\nradius = 2\n");
        assert!(e.contains("radius"), "{e}");
        let e = err("[chain]\nkind = \"tapered\"\ngrains = = 3\n");
        assert!(e.contains("line 3"), "{e}");
        let e = err("[chain]\nkind = \"conical\"\ngrains = 3\n");
        assert!(e.contains("conical"), "{e}");
        let e = err("[chain]\nkind = \"monodisperse\"\ngrains = 3\n[left]\nkind = \"wall\"\nmaterial = \"gold\"\n");
        assert!(e.contains("gold"), "{e}");
        let e = err("[chain]\nkind = \"monodisperse\"\ngrains = 3\n[material]\ndensity_mg_per_mm3 = 3.0\n");
        assert!(e.contains("d_coef_mm2_per_kn"), "{e}");
    }
}
