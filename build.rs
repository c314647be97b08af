//! The build id (`PTVERIFY_BUILD_ID`): a hash of the sources this binary is
//! built from (every file under src/, Cargo.toml, Cargo.lock). Each stage's
//! fingerprint includes it with the crate version, so a binary built from
//! other sources reruns a stage instead of calling the outputs of the old
//! one "up to date" (`stage::Fingerprint::new`).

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
    let mut paths = Vec::new();
    files(Path::new("src"), &mut paths);
    paths.push(PathBuf::from("Cargo.toml"));
    paths.push(PathBuf::from("Cargo.lock"));
    paths.sort();
    // FNV-1a, 64 bits: no dependency, and enough to tell two builds apart.
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    let mut feed = |bytes: &[u8]| {
        for &b in bytes {
            h ^= u64::from(b);
            h = h.wrapping_mul(0x0100_0000_01b3);
        }
    };
    for p in &paths {
        feed(p.to_string_lossy().as_bytes());
        feed(&[0]);
        feed(&std::fs::read(p).unwrap_or_default());
        feed(&[0]);
    }
    println!("cargo:rustc-env=PTVERIFY_BUILD_ID={h:016x}");
    println!("cargo:rerun-if-changed=src");
    println!("cargo:rerun-if-changed=Cargo.toml");
    println!("cargo:rerun-if-changed=Cargo.lock");
}
