//! The file watcher: notify events, debounced, turned into level and grade checks.
//!
//! Events are hints. A batch of debounced events names paths; each path maps to levels (a level
//! file itself, or a dependency of known levels via the dependency index, or a folder holding
//! known levels), and each such level is re-hashed by [`scheduler::check_level`], which schedules
//! only when the inputs digest changed. Colour grade files map to grades the same way (a grade
//! file itself, or one of its images), checked by `grades::check_grade`. Hidden paths (`.kiln/`) and editor noise are dropped.
//! An atomic-rename save (`write tmp; rename tmp level.gltf`) names the destination, which is
//! then re-hashed like any save. A full rescan runs at start, and whenever notify reports an
//! error or a `Rescan` flag (lost events, queue overflow).

use std::collections::BTreeSet;
use std::path::PathBuf;
use std::sync::Arc;
use std::time::Duration;

use notify_debouncer_full::notify::RecursiveMode;
use notify_debouncer_full::{DebounceEventResult, new_debouncer};
use tokio::sync::{mpsc, watch};
use tracing::{debug, info, warn};

use crate::error::{Error, ErrorKind, Result};
use crate::grades;
use crate::level;
use crate::scheduler;
use crate::state::{Shared, lock};

/// Starts watching and returns the task that handles events until `shutdown` turns true.
pub(crate) fn start(
    shared: Arc<Shared>,
    debounce: Duration,
    mut shutdown: watch::Receiver<bool>,
) -> Result<tokio::task::JoinHandle<()>> {
    let (tx, mut rx) = mpsc::unbounded_channel::<DebounceEventResult>();
    let mut debouncer = new_debouncer(debounce, None, move |res: DebounceEventResult| {
        let _ = tx.send(res);
    })
    .map_err(|e| {
        Error::new(
            ErrorKind::Watcher,
            format!("cannot start the file watcher: {e}"),
        )
    })?;
    debouncer
        .watch(&shared.project, RecursiveMode::Recursive)
        .map_err(|e| {
            Error::new(
                ErrorKind::Watcher,
                format!("cannot watch {}: {e}", shared.project.display()),
            )
        })?;
    Ok(tokio::spawn(async move {
        // Watching started before the first scan, so no save between the two is lost.
        rescan(&shared).await;
        loop {
            tokio::select! {
                _ = shutdown.changed() => break,
                batch = rx.recv() => match batch {
                    None => break,
                    Some(Ok(events)) => {
                        if events.iter().any(|e| e.need_rescan()) {
                            info!("watcher asked for a rescan");
                            rescan(&shared).await;
                            continue;
                        }
                        let paths: BTreeSet<PathBuf> =
                            events.iter().flat_map(|e| e.paths.iter().cloned()).collect();
                        handle_paths(&shared, paths).await;
                    }
                    Some(Err(errors)) => {
                        for e in &errors {
                            warn!(error = %e, "watcher error; rescanning");
                        }
                        rescan(&shared).await;
                    }
                },
            }
        }
        drop(debouncer);
    }))
}

/// Maps changed paths to levels and grades and checks each once, in path order.
async fn handle_paths(shared: &Arc<Shared>, paths: BTreeSet<PathBuf>) {
    let paths: BTreeSet<PathBuf> = paths
        .into_iter()
        .filter(|path| {
            path.starts_with(&shared.project)
                && !level::is_hidden(&shared.project, path)
                && !level::is_editor_noise(path)
        })
        .collect();
    let mut levels_to_check = BTreeSet::new();
    let mut grades_to_check = BTreeSet::new();
    let mut need_rescan = false;
    {
        let grades = lock(&shared.grades);
        for path in &paths {
            if level::is_grade_file(path) {
                grades_to_check.insert(path.clone());
            }
            for id in grades.by_dep.get(path).into_iter().flatten() {
                if let Some(g) = grades.by_id.get(id) {
                    grades_to_check.insert(g.abs.clone());
                }
            }
            if !path.exists() {
                for g in grades.by_id.values() {
                    if g.abs.starts_with(path) && &g.abs != path {
                        grades_to_check.insert(g.abs.clone());
                    }
                }
            }
        }
    }
    {
        let levels = lock(&shared.levels);
        for path in &paths {
            if level::is_level_file(path) {
                levels_to_check.insert(path.clone());
            }
            if let Some(ids) = levels.by_dep.get(path) {
                for id in ids {
                    if let Some(l) = levels.by_id.get(id) {
                        levels_to_check.insert(l.abs.clone());
                    }
                }
            }
            if path.is_dir() {
                // A folder moved in may hold levels nobody has seen.
                need_rescan = true;
            } else if !path.exists() {
                // A folder removed or moved away: its levels are gone.
                for l in levels.by_id.values() {
                    if l.abs.starts_with(path) && &l.abs != path {
                        levels_to_check.insert(l.abs.clone());
                    }
                }
            }
        }
    }
    if need_rescan {
        rescan(shared).await;
        return;
    }
    for abs in levels_to_check {
        debug!(path = %abs.display(), "change hint");
        scheduler::check_level(shared, abs).await;
    }
    for abs in grades_to_check {
        debug!(path = %abs.display(), "grade change hint");
        grades::check_grade(shared, abs).await;
    }
}

/// Checks every level and grade file on disk and every known one (known ones that vanished
/// are removed).
pub(crate) async fn rescan(shared: &Arc<Shared>) {
    let project = shared.project.clone();
    let follow = shared.follow_symlinks;
    let found = tokio::task::spawn_blocking(move || {
        Ok::<_, std::io::Error>((
            level::scan_levels(&project, follow)?,
            level::scan_grades(&project, follow)?,
        ))
    })
    .await;
    let (found, grades_found) = match found {
        Ok(Ok(found)) => found,
        Ok(Err(e)) => {
            warn!(error = %e, "rescan failed");
            return;
        }
        Err(e) => {
            warn!(error = %e, "rescan task failed");
            return;
        }
    };
    let mut all: BTreeSet<PathBuf> = found.into_iter().collect();
    all.extend(lock(&shared.levels).by_id.values().map(|l| l.abs.clone()));
    debug!(levels = all.len(), "rescan");
    for abs in all {
        scheduler::check_level(shared, abs).await;
    }
    let mut all: BTreeSet<PathBuf> = grades_found.into_iter().collect();
    all.extend(lock(&shared.grades).by_id.values().map(|g| g.abs.clone()));
    for abs in all {
        grades::check_grade(shared, abs).await;
    }
}
