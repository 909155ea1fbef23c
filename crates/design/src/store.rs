//! Saving and loading a search's checkpoint (refused when it belongs to
//! another search).

use crate::{
    Error, Result, cache::CHECKPOINT, cache::CHECKPOINT_VERSION, cache::Checkpoint, config::DesignConfig,
    config::Evaluation,
};
use std::path::Path;

fn fingerprint(config: &DesignConfig) -> String {
    format!("{config:?}")
}

pub(super) fn save(out: &Path, config: &DesignConfig, history: &[Evaluation]) -> Result<()> {
    let ck = Checkpoint {
        version: CHECKPOINT_VERSION,
        config: fingerprint(config),
        history: history.to_vec(),
    };
    let bytes = bincode::serde::encode_to_vec(&ck, bincode::config::standard()).map_err(|e| Error::Io {
        path: out.join(CHECKPOINT),
        message: e.to_string(),
    })?;
    let tmp = out.join(format!("{CHECKPOINT}.tmp"));
    let io = |p: &Path, e: std::io::Error| Error::Io {
        path: p.to_path_buf(),
        message: e.to_string(),
    };
    std::fs::write(&tmp, bytes).map_err(|e| io(&tmp, e))?;
    std::fs::rename(&tmp, out.join(CHECKPOINT)).map_err(|e| io(&out.join(CHECKPOINT), e))
}

pub(super) fn load(out: &Path, config: &DesignConfig) -> Result<Vec<Evaluation>> {
    let path = out.join(CHECKPOINT);
    let bytes = match std::fs::read(&path) {
        Ok(b) => b,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(Vec::new()),
        Err(e) => {
            return Err(Error::Io {
                path,
                message: e.to_string(),
            });
        }
    };
    let (ck, _): (Checkpoint, usize) =
        bincode::serde::decode_from_slice(&bytes, bincode::config::standard()).map_err(|e| Error::Io {
            path: path.clone(),
            message: format!("the checkpoint is corrupt or of another version ({e}); delete it or pass `force`"),
        })?;
    if ck.version != CHECKPOINT_VERSION || ck.config != fingerprint(config) {
        return Err(Error::Io {
            path,
            message: "the checkpoint belongs to another search (other settings or version): give another `out`, \
                      or `force` to start this one over"
                .into(),
        });
    }
    Ok(ck.history)
}
