//! The `swarmtwin` library: every stage's job as the CLI runs it (`src/main.rs` only parses flags), so that the
//! Python package (`sim/python`) calls the same functions. One module per subcommand; `python` runs the project's
//! Python stages (pycolmap, open3d); `report` writes `validate`'s HTML page.

pub mod bench;
pub mod fit_channel;
pub mod mesh;
pub mod ppo;
pub mod python;
pub mod reconstruct;
pub mod render;
pub mod report;
pub mod run;
pub mod serve;
pub mod simulate;
pub mod train;
pub mod validate;

use std::path::PathBuf;

/// A request to stop the job in progress between steps (the Python package sets it on Ctrl-C).
pub mod interrupt {
    use std::sync::atomic::{AtomicBool, Ordering};

    static REQUESTED: AtomicBool = AtomicBool::new(false);

    pub fn request() {
        REQUESTED.store(true, Ordering::SeqCst);
    }
    pub fn clear() {
        REQUESTED.store(false, Ordering::SeqCst);
    }
    pub fn requested() -> bool {
        REQUESTED.load(Ordering::SeqCst)
    }
}

/// The repository root this binary was built from (to find `.venv/` and shipped data from any directory).
pub fn repo_root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// Write `bytes` to `path` through a temporary file and a rename, so readers never see half a file.
pub fn write_atomic(path: &std::path::Path, bytes: &[u8]) -> std::io::Result<()> {
    let tmp = path.with_extension("tmp");
    std::fs::write(&tmp, bytes)?;
    std::fs::rename(&tmp, path)
}

/// Give Mesa's drivers a private runtime folder (`/tmp/swarmtwin-runtime-<uid>`, mode 0700) when
/// `XDG_RUNTIME_DIR` is unset or not a folder, as the Makefile does: without one every GPU stage prints
/// "error: XDG_RUNTIME_DIR is invalid or not set in the environment." before working normally. Call first thing
/// in `main`, before any thread exists (it sets an environment variable).
#[allow(unsafe_code)]
pub fn ensure_runtime_dir() {
    use std::os::unix::fs::{MetadataExt, PermissionsExt};
    let ok = std::env::var_os("XDG_RUNTIME_DIR").is_some_and(|d| std::path::Path::new(&d).is_dir());
    if ok {
        return;
    }
    let uid = std::fs::metadata("/proc/self").map_or(0, |m| m.uid());
    let dir = std::env::temp_dir().join(format!("swarmtwin-runtime-{uid}"));
    if std::fs::create_dir_all(&dir).is_ok() {
        let _ = std::fs::set_permissions(&dir, std::fs::Permissions::from_mode(0o700));
        // SAFETY: called by `main` before it starts any thread (see above).
        unsafe { std::env::set_var("XDG_RUNTIME_DIR", &dir) };
    }
}
