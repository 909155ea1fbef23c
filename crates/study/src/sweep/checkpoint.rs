//! The bincode checkpoint that makes a sweep resumable, and the atomic
//! writes of a sweep folder's files.

use super::{CHECKPOINT, grid::SweepConfig, points::PointIntegration, points::PointResult, points::Shard};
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

/// Version 5 is version 4 followed by an [`Extension`]; a version 4
/// checkpoint still loads (its sweep extrapolates nothing).
const CHECKPOINT_VERSION: u32 = 5;

/// What version 5 adds, encoded after the version 4 checkpoint: whether the
/// sweep extrapolates ([`SweepConfig::extrapolate`]) and how each point
/// held was computed ([`PointResult::integration`]), in the order of the
/// points held.
#[derive(Debug, Default, Serialize, Deserialize)]
struct Extension {
    extrapolate: bool,
    integration: Vec<Option<PointIntegration>>,
}

/// How long a sweep computes before its checkpoint saves wait for the disk:
/// before that a power loss may take at most this much of its work (its
/// checkpoint is then missing or refused as corrupt, and the sweep runs
/// again), and the wait (about half a millisecond here) would be a large
/// share of a short sweep. A sweep resumed from a checkpoint waits at
/// every save, so that a save never puts an unsynced file over a durable
/// one; interruptions (Ctrl-C, a kill) lose nothing either way: the file
/// system holds what the process wrote.
pub(super) const DURABLE_AFTER: std::time::Duration = std::time::Duration::from_secs(1);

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
/// durable record (once its sweep has run [`DURABLE_AFTER`]); should a
/// power loss take a derived file, `--resume` writes it again from the
/// checkpoint at once.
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

    /// Saves atomically and durably.
    pub fn save(&self, dir: &Path) -> Result<()> {
        self.save_as(dir, true)
    }

    /// Saves atomically; `durable`: waits for the disk too (else a power
    /// loss within the file system's commit interval may take it).
    pub(super) fn save_as(&self, dir: &Path, durable: bool) -> Result<()> {
        let ext = Extension {
            extrapolate: self.config.extrapolate,
            integration: self.results.iter().flatten().map(|r| r.integration.clone()).collect(),
        };
        let err = |e: bincode::error::EncodeError| io_err(&dir.join(CHECKPOINT), e);
        let mut bytes = bincode::serde::encode_to_vec(self, bincode::config::standard()).map_err(err)?;
        bytes.extend(bincode::serde::encode_to_vec(&ext, bincode::config::standard()).map_err(err)?);
        replace(&dir.join(CHECKPOINT), &bytes, durable)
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
            && v != 4
            && v < 100
        {
            return Err(Error::InvalidSetting {
                name: "checkpoint".into(),
                value: path.display().to_string(),
                allowed: format!(
                    "the checkpoint has format version {v} and this hertzchain reads version {CHECKPOINT_VERSION} \
                     (version 3 sweeps any scene key, version 5 extrapolates ensembles); rerun the sweep into a new folder, or with `force`"
                ),
            });
        }
        let (mut c, used): (Checkpoint, usize) = bincode::serde::decode_from_slice(&bytes, bincode::config::standard())
            .map_err(|e| corrupt(e.to_string()))?;
        let ext = match c.version {
            4 => Extension::default(),
            _ => {
                let (ext, more): (Extension, usize) =
                    bincode::serde::decode_from_slice(&bytes[used.min(bytes.len())..], bincode::config::standard())
                        .map_err(|e| corrupt(e.to_string()))?;
                if used + more != bytes.len() {
                    return Err(corrupt("unexpected length".into()));
                }
                ext
            }
        };
        let held = c.results.iter().flatten().count();
        let length_ok = if c.version == 4 {
            used == bytes.len()
        } else {
            ext.integration.len() == held
        };
        if !length_ok || !(c.version == 4 || c.version == CHECKPOINT_VERSION) || c.results.len() != c.config.len() {
            return Err(corrupt("unexpected length or version".into()));
        }
        c.version = CHECKPOINT_VERSION;
        c.config.extrapolate = ext.extrapolate;
        for (r, p) in c.results.iter_mut().flatten().zip(ext.integration) {
            r.integration = p;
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
