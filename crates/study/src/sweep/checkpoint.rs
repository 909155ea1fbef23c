//! The bincode checkpoint that makes a sweep resumable, and the atomic
//! writes of a sweep folder's files.

use super::{CHECKPOINT, grid::SweepConfig, points::PointResult, points::Shard};
use crate::{Error, Result};
use serde::{Deserialize, Serialize};
use std::fs;
use std::io::Write as _;
use std::path::Path;

/// The checkpoint: the config, the shard and every finished point.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Checkpoint {
    /// Format version.
    pub version: u32,
    /// The sweep.
    pub config: SweepConfig,
    /// The part of the grid this folder holds.
    pub shard: Shard,
    /// Results by grid index (None: not yet computed or not in this shard).
    pub results: Vec<Option<PointResult>>,
}

const CHECKPOINT_VERSION: u32 = 4;

pub(super) fn io_err(path: &Path, e: impl std::fmt::Display) -> Error {
    Error::Output {
        path: path.to_path_buf(),
        message: e.to_string(),
    }
}

/// Writes `bytes` to `path` atomically and durably: a temporary file in the
/// same folder, synced, then renamed over `path`.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<()> {
    replace(path, bytes, true)
}

/// Writes a file derived from the checkpoint (results.csv, ensemble.csv,
/// metadata.json) atomically but without waiting for the disk: a reader
/// sees the old file or the new one, never a part. The checkpoint is the
/// durable record; should a power loss take a derived file, `--resume`
/// writes it again from the checkpoint at once.
pub(super) fn write_derived(path: &Path, bytes: &[u8]) -> Result<()> {
    replace(path, bytes, false)
}

fn replace(path: &Path, bytes: &[u8], sync: bool) -> Result<()> {
    let tmp = path.with_extension("tmp");
    {
        let mut f = fs::File::create(&tmp).map_err(|e| io_err(&tmp, e))?;
        f.write_all(bytes).map_err(|e| io_err(&tmp, e))?;
        if sync {
            f.sync_all().map_err(|e| io_err(&tmp, e))?;
        }
    }
    fs::rename(&tmp, path).map_err(|e| io_err(path, e))
}

impl Checkpoint {
    pub(super) fn new(config: SweepConfig, shard: Shard) -> Self {
        let n = config.len();
        Checkpoint {
            version: CHECKPOINT_VERSION,
            config,
            shard,
            results: vec![None; n],
        }
    }

    /// Saves atomically.
    pub fn save(&self, dir: &Path) -> Result<()> {
        let bytes = bincode::serde::encode_to_vec(self, bincode::config::standard())
            .map_err(|e| io_err(&dir.join(CHECKPOINT), e))?;
        write_atomic(&dir.join(CHECKPOINT), &bytes)
    }

    /// Loads the checkpoint of a sweep folder, if there is one.
    pub fn load(dir: &Path) -> Result<Option<Checkpoint>> {
        let path = dir.join(CHECKPOINT);
        let bytes = match fs::read(&path) {
            Ok(b) => b,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(None),
            Err(e) => return Err(io_err(&path, e)),
        };
        let corrupt = |why: String| Error::InvalidSetting {
            name: "checkpoint".into(),
            value: path.display().to_string(),
            allowed: format!(
                "the checkpoint is corrupt or truncated ({why}); it was not used. Delete it, or run \
                 again with `force` to start the sweep over"
            ),
        };
        // The version comes first: a checkpoint of another format version
        // is named as such, not as corrupt.
        if let Ok((v, _)) = bincode::serde::decode_from_slice::<u32, _>(&bytes, bincode::config::standard())
            && v != CHECKPOINT_VERSION
            && v < 100
        {
            return Err(Error::InvalidSetting {
                name: "checkpoint".into(),
                value: path.display().to_string(),
                allowed: format!(
                    "the checkpoint has format version {v} and this hertzchain reads version {CHECKPOINT_VERSION} \
                     (version 3 sweeps any scene key); rerun the sweep into a new folder, or with `force`"
                ),
            });
        }
        let (c, used): (Checkpoint, usize) = bincode::serde::decode_from_slice(&bytes, bincode::config::standard())
            .map_err(|e| corrupt(e.to_string()))?;
        if used != bytes.len() || c.version != CHECKPOINT_VERSION || c.results.len() != c.config.len() {
            return Err(corrupt("unexpected length or version".into()));
        }
        Ok(Some(c))
    }

    /// Indices this folder should hold that are still missing.
    pub fn missing(&self) -> Vec<usize> {
        (0..self.results.len())
            .filter(|&i| self.shard.owns(i) && self.results[i].is_none())
            .collect()
    }
}
