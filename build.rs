//! Fingerprints the crate's own source at build time (`MOBIPULATOR_SOURCE_HASH`): FNV-1a 64 over the
//! path and bytes of every file under `src/`, in sorted order, then `Cargo.toml` and `Cargo.lock`
//! (the dependencies' versions decide results as much as the code). The harness version that batch
//! and calibration identities record carries it, so a journal written by other code is never taken
//! for this code's.

use std::path::{Path, PathBuf};

fn files(dir: &Path, out: &mut Vec<PathBuf>) {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return;
    };
    for e in entries.flatten() {
        let p = e.path();
        if p.is_dir() {
            files(&p, out);
        } else {
            out.push(p);
        }
    }
}

fn main() {
    let root = PathBuf::from(std::env::var("CARGO_MANIFEST_DIR").unwrap_or_else(|_| ".".into()));
    let mut paths = Vec::new();
    files(&root.join("src"), &mut paths);
    paths.sort();
    paths.push(root.join("Cargo.toml"));
    paths.push(root.join("Cargo.lock"));
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    let mut feed = |bytes: &[u8]| {
        for b in bytes {
            h ^= u64::from(*b);
            h = h.wrapping_mul(0x0000_0100_0000_01b3);
        }
    };
    for p in &paths {
        let rel = p.strip_prefix(&root).unwrap_or(p);
        // Forward slashes, so the fingerprint does not depend on the platform's separator.
        feed(rel.to_string_lossy().replace('\\', "/").as_bytes());
        feed(&[0]);
        feed(&std::fs::read(p).unwrap_or_default());
        feed(&[0]);
    }
    println!("cargo:rustc-env=MOBIPULATOR_SOURCE_HASH={h:016x}");
    println!("cargo:rerun-if-changed=src");
    println!("cargo:rerun-if-changed=Cargo.toml");
    println!("cargo:rerun-if-changed=Cargo.lock");
    println!("cargo:rerun-if-changed=build.rs");
}
