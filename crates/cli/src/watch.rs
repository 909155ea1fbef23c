//! What a single run shows while it works: a cost estimate before it
//! starts, a progress bar on a terminal when it is long, and Ctrl-C.

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use hertzchain_integrate::{CostEstimate, Flow, Halt, Observer, Reads, StepView};

/// A run estimated above this many seconds announces itself.
pub const LONG_RUN_S: f64 = 10.0;

/// Watches a run: halts it on Ctrl-C, draws its progress when asked.
#[derive(Debug)]
pub struct RunWatch {
    interrupt: Arc<AtomicBool>,
    bar: Option<indicatif::ProgressBar>,
    t_end_us: f64,
    count: u32,
    last: Instant,
}

impl RunWatch {
    /// A watch over a run to `t_end_us`; Ctrl-C (SIGINT) sets its flag
    /// from now on. `progress` draws a bar (on a terminal only).
    pub fn new(t_end_us: f64, progress: bool) -> Self {
        let interrupt = Arc::new(AtomicBool::new(false));
        // Without the handler Ctrl-C kills the process, as before.
        let _ = signal_hook::flag::register(signal_hook::consts::SIGINT, Arc::clone(&interrupt));
        let bar = progress.then(|| {
            let b = indicatif::ProgressBar::new(1000);
            b.set_style(
                indicatif::ProgressStyle::with_template("{bar:40} {msg}  elapsed {elapsed}  ETA {eta}")
                    .expect("valid template"),
            );
            b
        });
        RunWatch {
            interrupt,
            bar,
            t_end_us,
            count: 0,
            last: Instant::now(),
        }
    }

    /// Clears the bar.
    pub fn finish(&self) {
        if let Some(b) = &self.bar {
            b.finish_and_clear();
        }
    }
}

impl Observer for RunWatch {
    fn observe(&mut self, s: &StepView<'_>) -> Flow {
        if self.interrupt.load(Ordering::Relaxed) {
            return Flow::Halt(Halt::Interrupted);
        }
        self.count = self.count.wrapping_add(1);
        if let Some(b) = &self.bar
            && self.count.is_multiple_of(4096)
            && self.last.elapsed() > Duration::from_millis(200)
        {
            self.last = Instant::now();
            b.set_position((1000.0 * s.t_us / self.t_end_us).clamp(0.0, 1000.0) as u64);
            b.set_message(format!("t = {:.4} of {} µs, {} steps", s.t_us, self.t_end_us, s.step));
        }
        Flow::Continue
    }
    /// Time and step only.
    fn substep_reads(&self) -> Reads {
        Reads::Contacts(Vec::new())
    }
}

/// One line on what a long run will cost and why.
pub fn announce(e: &CostEstimate, integrator: &str, early_stop: bool) -> String {
    let time = if e.seconds < 120.0 {
        format!("{:.0} s", e.seconds)
    } else if e.seconds < 7200.0 {
        format!("{:.0} min", e.seconds / 60.0)
    } else if e.seconds < 172_800.0 {
        format!("{:.1} h", e.seconds / 3600.0)
    } else {
        format!("{:.1} days", e.seconds / 86_400.0)
    };
    format!(
        "note: this {integrator} run is estimated at ≈ {:.1e} steps, ≈ {time} on one core{}: the step follows \
         the shortest contact time, {:.2e} µs (contact {}); --max-steps K caps it, Ctrl-C stops it with what \
         it measured",
        e.steps,
        if early_stop {
            " (an upper bound: it stops at its first peaks)"
        } else {
            ""
        },
        e.contact_time_min_us,
        e.contact_min
    )
}
