//! Helpers of the tests that run the real `ddt-train` binary.
#![allow(dead_code)] // each test file uses part of them

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

/// Runs `ddt-train args` in `cwd`.
pub fn run(args: &[&str], cwd: &Path) -> Output {
    Command::new(env!("CARGO_BIN_EXE_ddt-train"))
        .args(args)
        .current_dir(cwd)
        .output()
        .unwrap_or_else(|e| panic!("running ddt-train {args:?}: {e}"))
}

/// Runs `ddt-train args`, which must succeed; returns its stdout then stderr.
pub fn ok(args: &[&str], cwd: &Path) -> String {
    let out = run(args, cwd);
    let text =
        String::from_utf8_lossy(&out.stdout).into_owned() + &String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "ddt-train {args:?} failed:\n{text}");
    text
}

/// Runs `ddt-train args`, which must fail; returns its stderr.
pub fn refused(args: &[&str], cwd: &Path) -> String {
    let out = run(args, cwd);
    assert!(
        !out.status.success(),
        "ddt-train {args:?} accepted bad input"
    );
    String::from_utf8_lossy(&out.stderr).into_owned()
}

/// An empty directory of this test process for test `name` of `suite`.
pub fn fresh(suite: &str, name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("ddt-{suite}-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap_or_else(|e| panic!("creating {}: {e}", d.display()));
    d
}

/// `ddt-train data create cartpole --preset fast --out FILE` in `cwd`.
pub fn cartpole_data(cwd: &Path, file: &str) {
    ok(
        &[
            "data", "create", "cartpole", "--preset", "fast", "--out", file,
        ],
        cwd,
    );
}
