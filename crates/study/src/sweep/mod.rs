//! Sweeps: a grid over any keys of a scene (the paper's (N, q, ω) among
//! them) run in parallel, checkpointed atomically, resumable, shardable and
//! mergeable.
//!
//! Grid points are numbered in a fixed order (the first axis outermost, the
//! last fastest), so results never depend on the thread count or on the
//! order in which points finish; `results.csv` is written from the full, ordered
//! result table and is byte-identical however the sweep was run (in one go,
//! killed and resumed, or in shards merged afterwards).

mod checkpoint;
mod extrapolated;
mod files;
mod grid;
mod merge;
mod points;
mod schedule;

/// File names inside a sweep folder.
pub const RESULTS: &str = "results.csv";
/// Metadata file.
pub const METADATA: &str = "metadata.json";
/// Checkpoint file (bincode).
pub const CHECKPOINT: &str = "checkpoint.bin";

pub use checkpoint::{Checkpoint, write_atomic};
pub use files::{ENSEMBLE, write_results};
pub use grid::{Axis, AxisValues, Point, SweepConfig};
pub use merge::{load_results, merge};
pub use points::{PointIntegration, PointResult, PointStatus, Shard};
pub use schedule::{SweepOptions, SweepSummary, run_sweep};

#[cfg(test)]
mod tests {
    use super::*;
    use hertzchain_integrate::Method;
    use schedule::compute;
    use std::fs;

    fn config() -> SweepConfig {
        SweepConfig::paper(
            vec![3, 4, 5],
            vec![0.0, 0.05],
            vec![0.0, 0.02],
            false,
            Method::Verlet { dt_us: None },
            1000.0,
        )
    }

    #[test]
    fn grid_order_and_shards() {
        let c = config();
        assert_eq!(c.len(), 12);
        let p = c.point(7);
        assert_eq!((p.grains, p.taper, p.omega), (4, 0.05, 0.02));
        let s = Shard::parse("1/3").unwrap();
        assert_eq!((0..12).filter(|&i| s.owns(i)).collect::<Vec<_>>(), vec![1, 4, 7, 10]);
        for bad in ["3/3", "0/0", "a/2", "2"] {
            assert!(Shard::parse(bad).is_err(), "{bad}");
        }
    }

    #[test]
    fn checkpoint_round_trip_and_corruption() {
        let dir = std::env::temp_dir().join(format!("hertzchain-ckpt-{}", std::process::id()));
        fs::create_dir_all(&dir).unwrap();
        let mut c = Checkpoint::new(config(), Shard::ALL);
        c.results[3] = Some(compute(&c.config, &c.config.doc().unwrap(), 3));
        c.save(&dir).unwrap();
        assert_eq!(Checkpoint::load(&dir).unwrap().unwrap(), c);
        // What version 5 keeps after the results: the sweep's extrapolation
        // and each point's integration.
        c.config.extrapolate = true;
        c.results[3].as_mut().unwrap().integration = Some(PointIntegration::Fallback("why".into()));
        c.results[5] = Some(compute(&c.config, &c.config.doc().unwrap(), 5));
        c.results[5].as_mut().unwrap().integration = Some(PointIntegration::Extrapolated);
        c.save(&dir).unwrap();
        let back = Checkpoint::load(&dir).unwrap().unwrap();
        assert_eq!(back, c);
        assert!(back.config.extrapolate);
        let bytes = fs::read(dir.join(CHECKPOINT)).unwrap();
        // Cut anywhere, in the results or in what follows them: refused.
        for cut in [bytes.len() / 2, bytes.len() - 1, bytes.len() - 5] {
            fs::write(dir.join(CHECKPOINT), &bytes[..cut]).unwrap();
            let e = Checkpoint::load(&dir).unwrap_err().to_string();
            assert!(
                e.contains("corrupt or truncated") && e.contains("`force`"),
                "{cut}: {e}"
            );
        }
        let mut longer = bytes.clone();
        longer.push(0);
        fs::write(dir.join(CHECKPOINT), &longer).unwrap();
        assert!(Checkpoint::load(&dir).is_err());
        let _ = fs::remove_dir_all(&dir);
    }
}
