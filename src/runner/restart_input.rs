//! What a restart starts from: the scene of a checkpoint's stored config, with the
//! `--set`s a restart may make, and the folder it writes into.

use super::RESTART_KEYS;
use crate::config::{self, Scene};
use crate::error::{Error, Result};
use crate::io::FolderUse;
use std::path::{Path, PathBuf};

/// The scene of a checkpoint's stored config with the `--set`s a restart may make.
pub(super) fn restart_scene(
    ck: &crate::state::Snapshot,
    checkpoint: &str,
    sets: &[String],
) -> Result<Scene> {
    for spec in sets {
        let key = spec.split_once('=').map(|(k, _)| k.trim()).unwrap_or(spec);
        if !RESTART_KEYS.contains(&key) {
            // An unknown key or a malformed --set gets its own message first.
            config::from_text(&ck.header.config, checkpoint, std::slice::from_ref(spec))?;
            return Err(Error::input(format!(
                "--set {key}: a restart cannot change `{key}`, it would change the physics of the run (allowed: {})",
                RESTART_KEYS.join(", ")
            )));
        }
    }
    let loaded = config::from_text(&ck.header.config, checkpoint, sets)?;
    // A bed from a file: its sizes are the checkpoint's (the file is not needed). The
    // speeds are not the file's; the impact estimate then takes free fall alone.
    let bed = (loaded.config.particles.distribution == "file").then(|| {
        let mut summary = config::bed_file::Summary::default();
        for r in &ck.store.radius {
            summary.add(2.0 * r, [0.0; 3], [0.0; 3]);
        }
        summary
    });
    let scene = Scene::new_with_bed(&loaded, bed)?;
    if scene.run.max_steps < ck.header.step {
        return Err(Error::input(format!(
            "{checkpoint}: run.max_steps = {} is below the checkpoint's step {}: a restart runs on to run.max_steps (allowed: >= {}; equal writes the results of the checkpoint's state)",
            scene.run.max_steps, ck.header.step, ck.header.step
        )));
    }
    Ok(scene)
}

/// Where a restart of the checkpoint at `path` writes (`--out`, or the checkpoint's own
/// folder), and whether that continues the run's folder.
pub(super) fn restart_folder(path: &Path, out: Option<&str>) -> (PathBuf, FolderUse) {
    let own_dir = match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    };
    let out_dir = out.map(PathBuf::from).unwrap_or_else(|| own_dir.clone());
    let same = |a: &Path, b: &Path| match (a.canonicalize(), b.canonicalize()) {
        (Ok(a), Ok(b)) => a == b,
        _ => false,
    };
    let usage = if same(&out_dir, &own_dir) {
        FolderUse::Continue
    } else {
        FolderUse::Fresh
    };
    (out_dir, usage)
}

/// A checkpoint that cannot be read while a job holds its folder is most likely being
/// replaced by that job (latest.h5 is renamed over at each checkpoint): say so, rather
/// than give the HDF5 library's words alone.
pub(super) fn read_while_written(path: &Path, e: Error) -> Error {
    let own_dir = match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p,
        _ => Path::new("."),
    };
    match crate::io::lock::FolderLock::holder_now(own_dir) {
        Some(who) => Error::input(format!(
            "{}: cannot be read: the folder is in use by {who}, which may be replacing the file; wait for that job to end or restart from a copy ({e})",
            path.display()
        )),
        None => e,
    }
}
