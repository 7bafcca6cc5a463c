//! Self-deleting scratch folders for the integration tests (issue 13 item 8 / issue 20: no
//! `demfem-*` litter in the temp dir after `make test`). Standalone (no crate imports), so a
//! test binary that needs only this includes it with `#[path = "common/scratch.rs"] mod scratch;`.
#![allow(dead_code)]

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};

static COUNT: AtomicUsize = AtomicUsize::new(0);

/// A fresh, empty folder `<temp>/demfem-<tag>-<pid>-<n>`, removed with everything in it when
/// dropped (also when the test panics). Set `DEMFEM_KEEP_SCRATCH=1` to keep it for debugging.
#[derive(Debug)]
pub struct Scratch(PathBuf);

impl Scratch {
    /// A new empty folder; `tag` names it for a human looking at the temp dir.
    pub fn new(tag: &str) -> Self {
        let n = COUNT.fetch_add(1, Ordering::Relaxed);
        let d = std::env::temp_dir().join(format!("demfem-{tag}-{}-{n}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).expect("scratch dir");
        Scratch(d)
    }

    /// The folder.
    pub fn path(&self) -> &Path {
        &self.0
    }
}

impl std::ops::Deref for Scratch {
    type Target = Path;
    fn deref(&self) -> &Path {
        &self.0
    }
}

impl AsRef<Path> for Scratch {
    fn as_ref(&self) -> &Path {
        &self.0
    }
}

impl Drop for Scratch {
    fn drop(&mut self) {
        if std::env::var_os("DEMFEM_KEEP_SCRATCH").is_none() {
            let _ = std::fs::remove_dir_all(&self.0);
        }
    }
}
