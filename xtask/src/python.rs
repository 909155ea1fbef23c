//! The Python package: `cargo xtask wheel` builds its abi3 wheel into
//! `dist/`, `cargo xtask pytest` installs that wheel into a fresh virtual
//! environment whose PATH has no cargo or rustc and runs `tests/python`
//! (and the examples) against the CLI.

use std::path::{Path, PathBuf};
use std::process::Command;

use anyhow::{Context, Result, bail};

use crate::root;

/// Builds the wheel with maturin (in the project's environment,
/// `target/python-venv`) and returns its path in `dist/`.
pub(crate) fn wheel(root: &Path) -> Result<PathBuf> {
    let python = venv_python(root)?;
    pip_install(&python, &["maturin>=1.9,<2"])?;
    let dist = root.join("dist");
    // (Only this build's wheel is left in dist/.)
    if dist.exists() {
        for e in std::fs::read_dir(&dist)? {
            let p = e?.path();
            if p.extension().is_some_and(|x| x == "whl") {
                std::fs::remove_file(&p)?;
            }
        }
    }
    let status = Command::new(&python)
        .current_dir(root)
        .args([
            "-m",
            "maturin",
            "build",
            "--release",
            "--strip",
            "--quiet",
            "--manifest-path",
            "crates/python/Cargo.toml",
        ])
        .arg("--out")
        .arg(&dist)
        .status()
        .context("maturin could not start")?;
    if !status.success() {
        bail!("maturin build failed");
    }
    let wheels: Vec<PathBuf> = std::fs::read_dir(&dist)?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "whl"))
        .collect();
    match wheels.as_slice() {
        [one] => Ok(one.clone()),
        other => bail!("dist/ holds {} wheels after the build, expected one", other.len()),
    }
}

/// The wheel installed into a fresh environment (`target/wheel-venv`,
/// made anew each time) with no cargo or rustc on PATH, then
/// `tests/python` run there against the CLI the Rust tests built.
pub(crate) fn pytest() -> Result<()> {
    let root = root();
    let wheel = wheel(&root)?;
    let venv = root.join("target/wheel-venv");
    if venv.exists() {
        std::fs::remove_dir_all(&venv).with_context(|| format!("remove {}", venv.display()))?;
    }
    let python = make_venv(&venv)?;
    let wheel_arg = wheel.to_string_lossy().into_owned();
    pip_install(&python, &[&wheel_arg, "numpy", "pandas", "pytest", "matplotlib"])?;
    // PATH without any directory that holds cargo or rustc: the package
    // must need neither.
    let path: Vec<PathBuf> = std::env::split_paths(&std::env::var_os("PATH").unwrap_or_default())
        .filter(|d| !d.join("cargo").exists() && !d.join("rustc").exists())
        .collect();
    let mut path = path;
    path.insert(0, venv.join("bin"));
    // (The CLI the tests compare with in the test profile the Rust tests
    // built: a release build of it cost 4.5 of CI's 24 minutes.)
    let cli = crate::reproduce::Bin::test_profile(&root)?;
    let status = Command::new(&python)
        .current_dir(&root)
        .args(["-m", "pytest", "-q", "tests/python"])
        .env("HERTZCHAIN_BIN", &cli)
        .env("HERTZCHAIN_WHEEL", &wheel)
        .env("PATH", std::env::join_paths(path)?)
        .env_remove("CARGO")
        .env_remove("RUSTC")
        .status()
        .context("pytest could not start")?;
    if !status.success() {
        bail!("pytest tests/python failed");
    }
    Ok(())
}

/// The interpreter of the project's virtual environment
/// (`target/python-venv`), created with `$PYTHON` (default `python3`) when
/// missing.
pub(crate) fn venv_python(root: &Path) -> Result<PathBuf> {
    let venv = root.join("target/python-venv");
    let python = venv.join("bin/python");
    if !python.exists() {
        make_venv(&venv)?;
    }
    Ok(python)
}

/// `pip install -q ARGS` into the environment of `python`, run from the
/// workspace root.
pub(crate) fn pip_install(python: &Path, args: &[&str]) -> Result<()> {
    let status = Command::new(python)
        .current_dir(root())
        .args(["-m", "pip", "install", "-q", "--disable-pip-version-check"])
        .args(args)
        .status()
        .context("pip could not start")?;
    if !status.success() {
        bail!("pip install {} failed", args.join(" "));
    }
    Ok(())
}

/// Creates the virtual environment `venv` with `$PYTHON` (default
/// `python3`) and returns its interpreter.
fn make_venv(venv: &Path) -> Result<PathBuf> {
    let py = std::env::var("PYTHON").unwrap_or_else(|_| "python3".into());
    let status = Command::new(&py)
        .args(["-m", "venv"])
        .arg(venv)
        .status()
        .with_context(|| format!("{py} could not start (the Python tests and peers need Python ≥ 3.9)"))?;
    if !status.success() {
        bail!("creating the virtual environment {} failed", venv.display());
    }
    Ok(venv.join("bin/python"))
}
