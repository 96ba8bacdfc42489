//! The `swarmtwin` library: every stage's job as the CLI runs it (`src/main.rs` only parses flags), so that the
//! Python package (`python`) calls the same functions. One module per subcommand; `python` runs the project's
//! Python stages (pycolmap, open3d); `report` writes `validate`'s HTML page.

pub mod bench;
pub mod cli;
pub mod dataset;
pub mod detector;
pub mod eval_tracks;
pub mod fit_channel;
pub mod import_site;
pub mod mesh;
pub mod ppo;
pub mod python;
pub mod reconstruct;
pub mod reference;
pub mod render;
pub mod report;
pub mod run;
pub mod serve;
pub mod simulate;
pub mod sweep;
pub mod train;
pub mod train_plot;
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
/// Read and parse a JSON file, naming it in the error.
pub fn read_json(path: &std::path::Path) -> anyhow::Result<serde_json::Value> {
    use anyhow::Context as _;
    let text =
        std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
    serde_json::from_str(&text).with_context(|| format!("parsing {}", path.display()))
}

pub fn write_atomic(path: &std::path::Path, bytes: &[u8]) -> std::io::Result<()> {
    let tmp = path.with_extension("tmp");
    std::fs::write(&tmp, bytes)?;
    std::fs::rename(&tmp, path)
}

/// The private runtime folder Mesa's drivers should get (`/tmp/swarmtwin-runtime-<uid>`, created with mode 0700)
/// when `XDG_RUNTIME_DIR` is unset or not a folder; None when the one set is fine (or the folder cannot be made).
/// Without one every GPU stage prints "error: XDG_RUNTIME_DIR is invalid or not set in the environment." before
/// working normally. The CLI sets it with [`ensure_runtime_dir`]; the Python package sets it in `os.environ`.
pub fn private_runtime_dir() -> Option<PathBuf> {
    use std::os::unix::fs::{MetadataExt, PermissionsExt};
    let ok = std::env::var_os("XDG_RUNTIME_DIR").is_some_and(|d| std::path::Path::new(&d).is_dir());
    if ok {
        return None;
    }
    let uid = std::fs::metadata("/proc/self").map_or(0, |m| m.uid());
    let dir = std::env::temp_dir().join(format!("swarmtwin-runtime-{uid}"));
    std::fs::create_dir_all(&dir).ok()?;
    std::fs::set_permissions(&dir, std::fs::Permissions::from_mode(0o700)).ok()?;
    Some(dir)
}

/// Set `XDG_RUNTIME_DIR` to [`private_runtime_dir`] when needed, as the Makefile does. Call first thing in
/// `main`, before any thread exists (it sets an environment variable).
#[allow(unsafe_code)]
pub fn ensure_runtime_dir() {
    if let Some(dir) = private_runtime_dir() {
        // SAFETY: called by `main` before it starts any thread (see above).
        unsafe { std::env::set_var("XDG_RUNTIME_DIR", &dir) };
    }
}
