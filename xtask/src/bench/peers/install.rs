//! Mitsuba 3 for the peer benchmark, installed when missing: the `mitsuba` wheel (with Dr.Jit)
//! from PyPI into a venv under `target/`, and the LLVM ≥ 16 shared library its `llvm_*`
//! variants load at run time, from the system's packages.

use anyhow::{Context, Result, bail};
use std::path::{Path, PathBuf};
use std::process::Command;

/// The Mitsuba release the figures are of (the driver's texel check guards the conventions
/// of any other).
const MITSUBA: &str = "mitsuba==3.9.1";

/// Debian packages of the LLVM shared library, newest first (Mitsuba needs ≥ 16).
const LLVM_PACKAGES: [&str; 5] = [
    "libllvm19",
    "libllvm18",
    "libllvm17",
    "libllvm16",
    "libllvm20",
];

/// A ready Mitsuba: the venv's interpreter and the LLVM library for `DRJIT_LIBLLVM_PATH`.
pub struct Mitsuba {
    /// `target/peers-venv/bin/python`.
    pub python: PathBuf,
    /// The `libLLVM` shared object Dr.Jit is pointed at.
    pub libllvm: PathBuf,
}

/// Runs `cmd`, failing with its name and output when it does not succeed.
fn run(cmd: &mut Command, what: &str) -> Result<()> {
    let out = cmd
        .output()
        .with_context(|| format!("cannot start {what}"))?;
    if !out.status.success() {
        bail!(
            "{what} failed ({}):\n{}{}",
            out.status,
            String::from_utf8_lossy(&out.stdout),
            String::from_utf8_lossy(&out.stderr)
        );
    }
    Ok(())
}

/// The venv under `target/peers-venv` with Mitsuba in it, made and filled when missing.
fn venv_python(root: &Path) -> Result<PathBuf> {
    let venv = root.join("target/peers-venv");
    let python = venv.join("bin/python");
    if !python.is_file() {
        println!("creating {} (python3 -m venv)", venv.display());
        run(
            Command::new("python3").args(["-m", "venv"]).arg(&venv),
            "python3 -m venv (on Debian: apt-get install python3-venv)",
        )?;
    }
    let has = Command::new(&python)
        .args(["-c", "import mitsuba, drjit"])
        .output()
        .is_ok_and(|o| o.status.success());
    if !has {
        println!("installing {MITSUBA} into {} (pip)", venv.display());
        run(
            Command::new(&python).args(["-m", "pip", "install", "--quiet", MITSUBA]),
            &format!("pip install {MITSUBA}"),
        )?;
    }
    Ok(python)
}

/// The LLVM major version of a `libLLVM` file name (`libLLVM-19.so`, `libLLVM.so.19.1`,
/// `libLLVM-14.0.6.so.1`), if it is one.
fn llvm_major(name: &str) -> Option<u32> {
    let rest = name.strip_prefix("libLLVM")?;
    let digits: String = rest
        .trim_start_matches(['-', '.'])
        .trim_start_matches("so.")
        .chars()
        .take_while(char::is_ascii_digit)
        .collect();
    digits.parse().ok()
}

/// The newest LLVM ≥ 16 shared library in the usual library folders.
fn find_libllvm() -> Option<PathBuf> {
    let mut dirs = vec![
        PathBuf::from("/usr/lib/x86_64-linux-gnu"),
        PathBuf::from("/usr/lib/aarch64-linux-gnu"),
        PathBuf::from("/usr/lib64"),
        PathBuf::from("/usr/lib"),
    ];
    if let Ok(entries) = std::fs::read_dir("/usr/lib") {
        dirs.extend(
            entries
                .flatten()
                .filter(|e| e.file_name().to_string_lossy().starts_with("llvm-"))
                .map(|e| e.path().join("lib")),
        );
    }
    let mut best: Option<(u32, PathBuf)> = None;
    for dir in dirs {
        let Ok(entries) = std::fs::read_dir(&dir) else {
            continue;
        };
        for e in entries.flatten() {
            let name = e.file_name().to_string_lossy().into_owned();
            if let Some(v) = llvm_major(&name).filter(|&v| v >= 16)
                && name.contains(".so")
                && best.as_ref().is_none_or(|(b, _)| v > *b)
            {
                best = Some((v, e.path()));
            }
        }
    }
    best.map(|(_, p)| p)
}

/// The LLVM library: `$DRJIT_LIBLLVM_PATH`, else one installed, else installed now with
/// apt-get (which needs root).
fn libllvm() -> Result<PathBuf> {
    if let Some(p) = std::env::var_os("DRJIT_LIBLLVM_PATH") {
        let p = PathBuf::from(p);
        if !p.is_file() {
            bail!("DRJIT_LIBLLVM_PATH={} is not a file", p.display());
        }
        return Ok(p);
    }
    if let Some(p) = find_libllvm() {
        return Ok(p);
    }
    println!("no LLVM >= 16 shared library found: installing one with apt-get");
    let mut updated = false;
    for pkg in LLVM_PACKAGES {
        let install = || {
            Command::new("apt-get")
                .args(["install", "-y", "-q", pkg])
                .env("DEBIAN_FRONTEND", "noninteractive")
                .output()
                .is_ok_and(|o| o.status.success())
        };
        if !install() && !updated {
            updated = true;
            let _ = run(
                Command::new("apt-get").args(["update", "-q"]),
                "apt-get update",
            );
            if !install() {
                continue;
            }
        }
        if let Some(p) = find_libllvm() {
            return Ok(p);
        }
    }
    bail!(
        "Mitsuba's llvm variants need the LLVM >= 16 shared library and none could be installed: \
         install it (Debian: apt-get install libllvm19) or set DRJIT_LIBLLVM_PATH to its libLLVM*.so"
    )
}

/// Mitsuba 3 and LLVM, installed first where missing.
pub fn ensure(root: &Path) -> Result<Mitsuba> {
    Ok(Mitsuba {
        python: venv_python(root)?,
        libllvm: libllvm()?,
    })
}

#[cfg(test)]
mod tests {
    use super::llvm_major;

    #[test]
    fn llvm_versions_are_read_from_debian_and_upstream_names() {
        assert_eq!(llvm_major("libLLVM-19.so"), Some(19));
        assert_eq!(llvm_major("libLLVM.so.19.1"), Some(19));
        assert_eq!(llvm_major("libLLVM-14.0.6.so.1"), Some(14));
        assert_eq!(llvm_major("libLLVM.so"), None);
        assert_eq!(llvm_major("libLLVMSupport.a"), None);
    }
}
