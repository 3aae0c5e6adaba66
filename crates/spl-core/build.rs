//! Records what built this workspace, for [`spl_core::record`]: the git
//! commit (`SPL_BUILD_GIT_COMMIT`, and `SPL_BUILD_GIT_DIRTY`: `true`, `false`
//! or `unknown`) and the rustc version (`SPL_BUILD_RUSTC`).
//!
//! The commit comes from `SPL_GIT_COMMIT` when that is set (a build from a
//! tarball or in a container without `.git`), else from `git rev-parse HEAD`
//! in the repository holding this crate; without git or without a
//! repository it is `unknown`. The script reruns when HEAD moves (a commit,
//! a checkout, a fetch that packs refs), not on every edit: the dirty flag
//! says whether tracked files differed from the commit at that moment.

use std::path::{Path, PathBuf};
use std::process::Command;

fn run(dir: &Path, cmd: &str, args: &[&str]) -> Option<String> {
    let out = Command::new(cmd)
        .args(args)
        .current_dir(dir)
        .output()
        .ok()?;
    out.status
        .success()
        .then(|| String::from_utf8_lossy(&out.stdout).trim().to_string())
}

/// The git directory of the repository that holds `dir` (a `.git` folder, or
/// the folder a `.git` file of a worktree points to) and the folder it lies in.
fn git_dir(dir: &Path) -> Option<(PathBuf, PathBuf)> {
    for d in dir.ancestors() {
        let dot = d.join(".git");
        if dot.is_dir() {
            return Some((dot, d.to_path_buf()));
        }
        if dot.is_file() {
            let text = std::fs::read_to_string(&dot).ok()?;
            let target = text.trim().strip_prefix("gitdir:")?.trim();
            return Some((d.join(target), d.to_path_buf()));
        }
    }
    None
}

/// Tells cargo to rerun this script when HEAD or the branch it names moves.
fn watch_head(git: &Path) {
    let head = git.join("HEAD");
    println!("cargo:rerun-if-changed={}", head.display());
    // A worktree keeps its own HEAD; refs live in the common git directory.
    let common = std::fs::read_to_string(git.join("commondir"))
        .map(|c| git.join(c.trim()))
        .unwrap_or_else(|_| git.to_path_buf());
    // Only files that exist: cargo takes a missing one as always changed, which
    // rebuilt this crate and every crate above it on each build of a repository
    // without packed refs.
    let watch = |p: PathBuf| {
        if p.exists() {
            println!("cargo:rerun-if-changed={}", p.display());
        }
    };
    watch(common.join("packed-refs"));
    if let Some(r) = std::fs::read_to_string(&head)
        .ok()
        .and_then(|h| h.trim().strip_prefix("ref:").map(|r| r.trim().to_string()))
    {
        watch(common.join(r));
    }
}

fn main() {
    println!("cargo:rerun-if-env-changed=SPL_GIT_COMMIT");
    println!("cargo:rerun-if-changed=build.rs");
    let manifest = PathBuf::from(std::env::var_os("CARGO_MANIFEST_DIR").expect("set by cargo"));
    let (commit, dirty) = match std::env::var("SPL_GIT_COMMIT") {
        Ok(c) if !c.trim().is_empty() => (c.trim().to_string(), "unknown".to_string()),
        _ => match git_dir(&manifest) {
            Some((git, root)) => {
                watch_head(&git);
                let commit = run(&root, "git", &["rev-parse", "HEAD"])
                    .filter(|c| !c.is_empty())
                    .unwrap_or_else(|| "unknown".into());
                let dirty = match run(
                    &root,
                    "git",
                    &["status", "--porcelain", "--untracked-files=no"],
                ) {
                    Some(s) => (!s.is_empty()).to_string(),
                    None => "unknown".into(),
                };
                (commit, dirty)
            }
            None => ("unknown".into(), "unknown".into()),
        },
    };
    let rustc = std::env::var("RUSTC").unwrap_or_else(|_| "rustc".into());
    let rustc = run(&manifest, &rustc, &["-V"])
        .filter(|v| !v.is_empty())
        .unwrap_or_else(|| "unknown".into());
    println!("cargo:rustc-env=SPL_BUILD_GIT_COMMIT={commit}");
    println!("cargo:rustc-env=SPL_BUILD_GIT_DIRTY={dirty}");
    println!("cargo:rustc-env=SPL_BUILD_RUSTC={rustc}");
}
