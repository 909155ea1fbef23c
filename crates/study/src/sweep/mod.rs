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
pub use points::{PointResult, PointStatus, Shard};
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
        let bytes = fs::read(dir.join(CHECKPOINT)).unwrap();
        fs::write(dir.join(CHECKPOINT), &bytes[..bytes.len() / 2]).unwrap();
        let e = Checkpoint::load(&dir).unwrap_err().to_string();
        assert!(e.contains("corrupt or truncated") && e.contains("`force`"), "{e}");
    }
}
