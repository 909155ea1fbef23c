//! Figures (plotters): PNG through the bitmap backend with the embedded
//! DejaVu Sans, or SVG when the output's name ends in `.svg`.

use plotters::style::FontStyle;

/// Draws `$body` on a canvas `$root` of `$size` pixels writing `$out`: an
/// SVG file when its name ends in `.svg`, else a PNG. The body is expanded
/// once per backend (it is generic code), so `?` and `return` act on the
/// enclosing function.
macro_rules! on_canvas {
    ($out:expr, $size:expr, |$root:ident| $body:block) => {{
        let out: &std::path::Path = $out;
        let size: (u32, u32) = $size;
        if out.extension().is_some_and(|e| e.eq_ignore_ascii_case("svg")) {
            let $root = SVGBackend::new(out, size).into_drawing_area();
            $body
        } else {
            let $root = BitMapBackend::new(out, size).into_drawing_area();
            $body
        }
    }};
}

mod calibration;
mod chain;
mod chains;
mod command;
mod convergence;
mod fit;
mod hardsphere;
mod line;
mod overlay;
mod phase;
mod series;
mod spacetime;
mod work_precision;

pub use calibration::calibration;
pub use chain::chain;
pub use chains::chains;
pub(crate) use command::{PlotCommand, plot_command};
pub use convergence::convergence;
pub use fit::fit;
pub use hardsphere::hardsphere;
pub use line::line;
pub use overlay::overlay;
pub use phase::phase;
pub use series::series;
pub(crate) use spacetime::open_series;
pub use spacetime::spacetime;
pub use work_precision::work_precision;

/// Registers the embedded font once; text then needs no system fonts.
pub fn register_fonts() {
    static ONCE: std::sync::Once = std::sync::Once::new();
    ONCE.call_once(|| {
        let _ = plotters::style::register_font("sans-serif", FontStyle::Normal, dejavu::sans::regular());
        let _ = plotters::style::register_font("sans-serif", FontStyle::Bold, dejavu::sans::bold());
    });
}

pub(super) fn decade_floor(x: f64) -> f64 {
    10f64.powf(x.log10().floor())
}
pub(super) fn decade_ceil(x: f64) -> f64 {
    10f64.powf(x.log10().ceil())
}

#[cfg(test)]
mod tests {
    use super::series::column_label;

    #[test]
    fn colour_bar_ticks_do_not_repeat() {
        // The Fig. 10 difference map spans about −0.0017…0.0012: at three
        // decimals two ticks both read −0.001.
        let f = super::phase::tick_decimals(-0.0017, 0.0012, 6);
        let ticks: Vec<String> = (0..6).map(|i| f(-0.0015 + 0.0005 * i as f64)).collect();
        let mut unique = ticks.clone();
        unique.dedup();
        assert_eq!(unique.len(), ticks.len(), "{ticks:?}");
        assert_eq!(super::phase::tick_decimals(0.0, 0.35, 6)(0.3), "0.30");
    }

    #[test]
    fn series_columns_are_labelled_by_quantity_and_unit() {
        assert_eq!(
            column_label("ke_j_g20"),
            (
                "kinetic energy of grain 20".to_string(),
                "kinetic energy (J)".to_string()
            )
        );
        assert_eq!(column_label("force_kn_c19").1, "contact force (kN)");
        assert_eq!(column_label("force_kn_c19").0, "contact force at contact 19");
        assert_eq!(column_label("e_total_j").1, "total energy (J)");
        assert_eq!(column_label("mystery").0, "mystery");
    }
}
