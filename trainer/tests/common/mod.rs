//! Helpers of the tests that run the real `ddt-train` binary.
#![allow(dead_code)] // each test file uses part of them

use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Output, Stdio};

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

/// A `ddt-train serve` process, killed when dropped (also when a check fails and the test
/// unwinds).
pub struct ServiceProcess(pub Child);

impl Drop for ServiceProcess {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

/// Starts `ddt-train serve` on `db` (no explorer files, the admin token in `dir/admin-token`)
/// with `extra` flags; returns the process and its base URL.
pub fn serve(dir: &Path, db: &str, extra: &[&str]) -> (ServiceProcess, String) {
    let mut child = Command::new(env!("CARGO_BIN_EXE_ddt-train"))
        .args(["serve", "--addr", "127.0.0.1:0", "--db", db, "--www"])
        .arg(dir.join("no-www"))
        .arg("--admin-token-file")
        .arg(dir.join("admin-token"))
        .args(extra)
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .unwrap_or_else(|e| panic!("starting ddt-train serve: {e}"));
    let mut line = String::new();
    BufReader::new(child.stdout.take().expect("piped stdout"))
        .read_line(&mut line)
        .unwrap_or_else(|e| panic!("reading the service's first line: {e}"));
    let base = line
        .split_whitespace()
        .find(|w| w.starts_with("http://"))
        .unwrap_or_else(|| panic!("no address in {line:?}"))
        .to_string();
    (ServiceProcess(child), base)
}
