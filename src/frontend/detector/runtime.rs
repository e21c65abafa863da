//! Finding and loading the ONNX Runtime library once per process.
//!
//! `ort` is built with `load-dynamic`: nothing is downloaded or linked at build
//! time, and the library comes from the pip `onnxruntime` wheel that
//! `scripts/setup_python.sh` installs (1.32; `ort` 2.0.0-rc.15 needs ≥ 1.31).
//! Looked for, in order: `ORT_DYLIB_PATH`, then the wheel inside `.venv` of the
//! working directory and of the source tree rowslam was built from.

use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use ort::environment::Environment;

/// The process's ONNX Runtime environment, made on first use.
pub fn environment() -> Result<&'static Environment, String> {
    static ENV: OnceLock<Result<Environment, String>> = OnceLock::new();
    ENV.get_or_init(|| {
        let library = library()?;
        ort::init_from(&library)
            .map_err(|e| format!("cannot load {}: {e}", library.display()))?
            .with_name("rowslam")
            .build()
            .map_err(|e| format!("{}: cannot start an environment: {e}", library.display()))
    })
    .as_ref()
    .map_err(Clone::clone)
}

/// The library file: `ORT_DYLIB_PATH`, or the pip wheel's in a `.venv`.
pub fn library() -> Result<PathBuf, String> {
    if let Some(path) = std::env::var_os("ORT_DYLIB_PATH").filter(|p| !p.is_empty()) {
        let path = PathBuf::from(path);
        return if path.is_file() {
            Ok(path)
        } else {
            Err(format!("ORT_DYLIB_PATH={} is not a file", path.display()))
        };
    }
    let roots = [
        PathBuf::from("."),
        PathBuf::from(env!("CARGO_MANIFEST_DIR")),
    ];
    let mut tried = Vec::new();
    for root in roots {
        let lib = root.join(".venv").join("lib");
        tried.push(lib.display().to_string());
        if let Some(found) = wheel_library(&lib) {
            return Ok(found);
        }
    }
    Err(format!(
        "the ONNX Runtime library was not found: set ORT_DYLIB_PATH to libonnxruntime.so \
         (`pip install onnxruntime==1.32.0` puts it in site-packages/onnxruntime/capi/, \
         scripts/setup_python.sh installs it in .venv); looked in {}",
        tried.join(", ")
    ))
}

/// `lib/python3.*/site-packages/onnxruntime/capi/libonnxruntime.so.*` under `lib`.
fn wheel_library(lib: &Path) -> Option<PathBuf> {
    let mut found: Vec<PathBuf> = std::fs::read_dir(lib)
        .ok()?
        .flatten()
        .map(|e| e.path().join("site-packages/onnxruntime/capi"))
        .filter_map(|capi| std::fs::read_dir(capi).ok())
        .flat_map(|dir| dir.flatten().map(|e| e.path()))
        .filter(|p| {
            p.file_name()
                .and_then(|n| n.to_str())
                .is_some_and(|n| n.starts_with("libonnxruntime.so."))
        })
        .collect();
    found.sort();
    found.pop()
}
