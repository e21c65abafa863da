//! Helpers the command-line tests share: run the binary, scratch folders, and
//! the Python with the tools the outputs are checked in.

#![allow(dead_code, clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

pub fn rowslam(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_rowslam"))
        .args(args)
        .output()
        .unwrap()
}

/// Runs rowslam, asserts success, returns stdout.
pub fn ok(args: &[&str]) -> String {
    let out = rowslam(args);
    assert!(
        out.status.success(),
        "rowslam {args:?} failed:\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8(out.stdout).unwrap()
}

/// Runs rowslam, asserts failure, returns stderr.
pub fn err(args: &[&str]) -> String {
    let out = rowslam(args);
    assert!(!out.status.success(), "rowslam {args:?} should have failed");
    String::from_utf8(out.stderr).unwrap()
}

/// A fresh folder `rowslam-<group>-<pid>-<name>` under the temporary directory.
pub fn scratch(group: &str, name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("rowslam-{group}-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

pub fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// ROWSLAM_TOOLS_PYTHON, else the repository's .venv (scripts/setup_python.sh).
pub fn tools_python() -> Option<PathBuf> {
    std::env::var_os("ROWSLAM_TOOLS_PYTHON")
        .map(PathBuf::from)
        .or_else(|| {
            Some(Path::new(env!("CARGO_MANIFEST_DIR")).join(".venv/bin/python"))
                .filter(|p| p.exists())
        })
}
