//! Merging shard folders into one sweep, and loading a finished sweep.

use super::{checkpoint::Checkpoint, checkpoint::io_err, files::write_metadata, files::write_results, points::Shard};
use crate::{Error, Result};
use std::fs;
use std::path::{Path, PathBuf};
use std::time::SystemTime;

/// Joins shard folders into `out`: they must hold the same sweep, distinct
/// shards of one count, and together every point.
pub fn merge(dirs: &[PathBuf], out: &Path, extra: serde_json::Value) -> Result<usize> {
    let bad = |why: String| Error::InvalidSetting {
        name: "merge".into(),
        value: dirs
            .iter()
            .map(|d| d.display().to_string())
            .collect::<Vec<_>>()
            .join(" "),
        allowed: why,
    };
    let mut merged: Option<Checkpoint> = None;
    let mut seen = Vec::new();
    for d in dirs {
        let c = Checkpoint::load(d)?.ok_or_else(|| bad(format!("{} holds no sweep checkpoint", d.display())))?;
        if let Some(m) = &merged
            && (m.config != c.config || m.shard.count != c.shard.count)
        {
            return Err(bad(format!(
                "{} holds a different sweep (axes, settings or shard count differ); \
                 only shards of one sweep can be merged",
                d.display()
            )));
        }
        if seen.contains(&c.shard.shard) {
            return Err(bad(format!("shard {}/{} is given twice", c.shard.shard, c.shard.count)));
        }
        seen.push(c.shard.shard);
        match &mut merged {
            None => merged = Some(c),
            Some(m) => {
                for (slot, r) in m.results.iter_mut().zip(c.results) {
                    if slot.is_none() {
                        *slot = r;
                    }
                }
            }
        }
    }
    let mut m = merged.ok_or_else(|| bad("give at least one folder".into()))?;
    let missing = m.results.iter().filter(|r| r.is_none()).count();
    if missing > 0 {
        return Err(bad(format!(
            "{missing} of {} points are missing (unfinished or absent shards); finish them with `resume`",
            m.results.len()
        )));
    }
    m.shard = Shard::ALL;
    fs::create_dir_all(out).map_err(|e| io_err(out, e))?;
    m.save(out)?;
    write_results(&m, out)?;
    write_metadata(&m, out, SystemTime::now(), 0.0, extra, None)?;
    Ok(m.results.len())
}

/// Reads a sweep folder's checkpoint (for plotting and fitting).
pub fn load_results(dir: &Path) -> Result<Checkpoint> {
    Checkpoint::load(dir)?.ok_or_else(|| Error::InvalidSetting {
        name: "input".into(),
        value: dir.display().to_string(),
        allowed: "a folder written by `hertzchain sweep` (it holds checkpoint.bin)".into(),
    })
}
