//! Output-folder ownership: what a tool may clear in its `--out` folder, and in which order.
//!
//! A tool describes its own outputs with an [`OutputSet`]: its manifests (written last, so a
//! folder holding them is complete), a record removed last when clearing (such as the dataset's
//! options), and a predicate for the rest of its names. A file is the tool's own when the
//! predicate accepts it, a previous manifest lists it, or it is a leftover temporary file of the
//! atomic writer. A folder holding any other file is refused unless `--force`, which clears only
//! what the tool owns and leaves the rest alone.
//!
//! Clearing removes the manifests first (and syncs the folder), so a kill while clearing or
//! while writing again never leaves an old manifest beside a missing or half-written file.
//!
//! Manifests list files as `{"path": "a/b.png", "bytes": N, "crc32": "0x..."}` entries
//! ([`file_entry`], [`verify_entry`]) so a reader can check completeness.

use crate::atomic::TEMP_PREFIX;
use serde_json::{json, Value};
use std::fs::File;
use std::io::Read;
use std::path::{Component, Path};

/// Deepest sub-folder a tool writes (`DIR/sub/file`); anything deeper is not the tool's.
pub const MAX_DEPTH: usize = 2;
/// Most entries scanned in an output folder (a larger folder is refused, not walked for ever).
pub const MAX_ENTRIES: usize = 1_000_000;
/// Cap on a previous manifest read to learn the files it lists.
pub const MAX_MANIFEST_BYTES: u64 = 64 << 20;

/// The files a tool writes into its output folder.
pub struct OutputSet<'a> {
    /// Tool name for messages (`regolith run`).
    pub tool: &'a str,
    /// Manifests in the order they are written; cleared first, last-written first.
    pub manifests: &'a [&'a str],
    /// Per-item manifests (such as a dataset frame's meta), removed right after `manifests` so
    /// that none is left beside a file already removed.
    pub item_manifest: &'a dyn Fn(&str) -> bool,
    /// Files removed after every other owned file (a record of how the folder was made).
    pub removed_last: &'a [&'a str],
    /// Whether a `/`-separated path relative to the folder is one of the tool's own names.
    pub owns: &'a dyn Fn(&str) -> bool,
}

/// What an output folder holds, as `/`-separated paths relative to it (sorted).
#[derive(Debug, Default, Clone, PartialEq, Eq)]
pub struct Scan {
    /// Files the tool may remove.
    pub owned: Vec<String>,
    /// Files the tool did not write.
    pub foreign: Vec<String>,
}

fn is_temp(rel: &str) -> bool {
    rel.rsplit('/')
        .next()
        .is_some_and(|n| n.starts_with(TEMP_PREFIX))
}

/// A manifest's `files[].path` strings that are plain relative paths inside the folder.
fn listed_by(manifest: &Path) -> Vec<String> {
    let Ok(v) = crate::json::read_json(manifest, MAX_MANIFEST_BYTES) else {
        return Vec::new();
    };
    let Some(files) = v.get("files").and_then(Value::as_array) else {
        return Vec::new();
    };
    files
        .iter()
        .filter_map(|f| f.get("path").and_then(Value::as_str))
        .filter(|p| {
            Path::new(p)
                .components()
                .all(|c| matches!(c, Component::Normal(_)))
        })
        .map(str::to_string)
        .collect()
}

/// Lists `dir` (which need not exist) and sorts its files into owned and foreign.
pub fn scan(dir: &Path, set: &OutputSet) -> Result<Scan, String> {
    let mut s = Scan::default();
    if !dir.exists() {
        return Ok(s);
    }
    if !dir.is_dir() {
        return Err(format!(
            "--out {}: is a file; --out names a directory",
            dir.display()
        ));
    }
    let mut listed = Vec::new();
    for m in set.manifests {
        listed.extend(listed_by(&dir.join(m)));
    }
    // Explicit stack of (relative folder, depth): bounded by MAX_DEPTH and MAX_ENTRIES.
    let mut stack = vec![(String::new(), 1usize)];
    let mut seen = 0usize;
    while let Some((rel_dir, depth)) = stack.pop() {
        let abs = if rel_dir.is_empty() {
            dir.to_path_buf()
        } else {
            dir.join(&rel_dir)
        };
        let entries = std::fs::read_dir(&abs)
            .map_err(|e| format!("--out {}: cannot list: {e}", abs.display()))?;
        for entry in entries {
            let entry = entry.map_err(|e| format!("--out {}: cannot list: {e}", abs.display()))?;
            seen += 1;
            if seen > MAX_ENTRIES {
                return Err(format!(
                    "--out {}: holds more than {MAX_ENTRIES} entries; choose an empty folder",
                    dir.display()
                ));
            }
            let name = entry.file_name().to_string_lossy().into_owned();
            let rel = if rel_dir.is_empty() {
                name
            } else {
                format!("{rel_dir}/{name}")
            };
            let kind = entry
                .file_type()
                .map_err(|e| format!("--out {}: cannot list: {e}", abs.display()))?;
            if kind.is_dir() {
                if depth < MAX_DEPTH {
                    stack.push((rel, depth + 1));
                } else {
                    s.foreign.push(rel);
                }
            } else if (set.owns)(&rel)
                || set.manifests.contains(&rel.as_str())
                || set.removed_last.contains(&rel.as_str())
                || is_temp(&rel)
                || listed.contains(&rel)
            {
                s.owned.push(rel);
            } else {
                s.foreign.push(rel);
            }
        }
    }
    s.owned.sort();
    s.foreign.sort();
    Ok(s)
}

/// The one-line refusal for a folder holding `file`, which the tool did not write.
pub fn foreign_error(dir: &Path, set: &OutputSet, file: &str) -> String {
    format!(
        "--out {}: holds {file}, which {} did not write; choose an empty or new folder, or pass --force to clear {}'s own files there first (other files are left alone)",
        dir.display(),
        set.tool,
        set.tool
    )
}

/// Refuses a folder holding foreign files unless `force`.
pub fn check(dir: &Path, set: &OutputSet, force: bool) -> Result<Scan, String> {
    let s = scan(dir, set)?;
    match s.foreign.first() {
        Some(f) if !force => Err(foreign_error(dir, set, f)),
        _ => Ok(s),
    }
}

fn sync_folder(dir: &Path) -> Result<(), String> {
    File::open(dir)
        .and_then(|f| f.sync_all())
        .map_err(|e| format!("{}: cannot sync the folder: {e}", dir.display()))
}

fn remove(dir: &Path, rel: &str) -> Result<(), String> {
    let p = dir.join(rel);
    match std::fs::remove_file(&p) {
        Ok(()) => Ok(()),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(()),
        Err(e) => Err(format!("{}: cannot remove: {e}", p.display())),
    }
}

/// Removes the manifest `path` if present and syncs its folder: the first step of writing again
/// into a place an earlier run finished, so a kill cannot leave the old manifest beside new,
/// half-written files.
pub fn retire_manifest(path: &Path) -> Result<(), String> {
    let (dir, name) = match (path.parent(), path.file_name()) {
        (Some(d), Some(n)) if !d.as_os_str().is_empty() => (d, n),
        (_, Some(n)) => (Path::new("."), n),
        _ => return Err(format!("{}: not a file name", path.display())),
    };
    remove(dir, &name.to_string_lossy())?;
    if dir.exists() {
        sync_folder(dir)?;
    }
    Ok(())
}

/// Removes the owned files of `scan` that `keep` does not keep: the manifests first
/// (last-written first), then the per-item manifests, each step synced, then the rest, then
/// [`OutputSet::removed_last`].
pub fn clear(
    dir: &Path,
    set: &OutputSet,
    scan: &Scan,
    keep: &dyn Fn(&str) -> bool,
) -> Result<(), String> {
    if !dir.exists() {
        return Ok(());
    }
    for m in set.manifests.iter().rev() {
        remove(dir, m)?;
    }
    sync_folder(dir)?;
    let gone = |r: &str| !keep(r) && !set.manifests.contains(&r);
    let mut synced = Vec::new();
    for r in scan
        .owned
        .iter()
        .filter(|r| (set.item_manifest)(r) && gone(r))
    {
        remove(dir, r)?;
        let parent = Path::new(r)
            .parent()
            .map(Path::to_path_buf)
            .unwrap_or_default();
        if !synced.contains(&parent) {
            synced.push(parent);
        }
    }
    for p in &synced {
        sync_folder(&dir.join(p))?;
    }
    let last = |r: &str| set.removed_last.contains(&r);
    for r in &scan.owned {
        if gone(r) && !last(r) && !(set.item_manifest)(r) {
            remove(dir, r)?;
        }
    }
    for r in set.removed_last {
        if scan.owned.iter().any(|o| o == r) && !keep(r) {
            remove(dir, r)?;
        }
    }
    sync_folder(dir)
}

/// Makes `dir` ready for a fresh write: refuses foreign files unless `force`, creates the folder
/// and clears every owned file (manifests first).
pub fn prepare(dir: &Path, set: &OutputSet, force: bool) -> Result<(), String> {
    let s = check(dir, set, force)?;
    std::fs::create_dir_all(dir).map_err(|e| {
        format!(
            "--out {}: cannot create the output directory: {e}",
            dir.display()
        )
    })?;
    clear(dir, set, &s, &|_| false)
}

/// The manifest entry of `dir/rel`: path, byte length and CRC-32 (IEEE) of its content.
pub fn file_entry(dir: &Path, rel: &str) -> Result<Value, String> {
    let p = dir.join(rel);
    let (bytes, crc) =
        measure(&p).map_err(|e| format!("{}: cannot read back: {e}", p.display()))?;
    Ok(json!({ "path": rel, "bytes": bytes, "crc32": format!("0x{crc:08x}") }))
}

fn measure(p: &Path) -> std::io::Result<(u64, u32)> {
    let mut f = File::open(p)?;
    let mut crc = regolith_core::crc32::Crc32::new();
    let mut buf = vec![0u8; 1 << 16];
    let mut n = 0u64;
    loop {
        let k = f.read(&mut buf)?;
        if k == 0 {
            break;
        }
        crc.update(&buf[..k]);
        n += k as u64;
    }
    Ok((n, crc.finish()))
}

/// Checks that the file a manifest entry names exists with the listed length and CRC-32.
pub fn verify_entry(dir: &Path, entry: &Value) -> Result<(), String> {
    let rel = entry
        .get("path")
        .and_then(Value::as_str)
        .ok_or("a manifest entry has no path")?;
    if !Path::new(rel)
        .components()
        .all(|c| matches!(c, Component::Normal(_)))
    {
        return Err(format!("manifest path {rel:?} leaves the folder"));
    }
    let want = (
        entry.get("bytes").and_then(Value::as_u64),
        entry.get("crc32").and_then(Value::as_str),
    );
    let p = dir.join(rel);
    let (n, crc) = measure(&p).map_err(|e| format!("{}: {e}", p.display()))?;
    let got_crc = format!("0x{crc:08x}");
    if want != (Some(n), Some(got_crc.as_str())) {
        return Err(format!(
            "{}: {n} bytes, CRC-32 {got_crc}; the manifest lists {:?} bytes, CRC-32 {:?}",
            p.display(),
            want.0,
            want.1
        ));
    }
    Ok(())
}

/// Checks every entry of a manifest's `files` array.
pub fn verify_manifest(dir: &Path, manifest: &Value) -> Result<usize, String> {
    let files = manifest
        .get("files")
        .and_then(Value::as_array)
        .ok_or("the manifest has no files list")?;
    for f in files {
        verify_entry(dir, f)?;
    }
    Ok(files.len())
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::path::PathBuf;

    fn tmp(name: &str) -> PathBuf {
        let d =
            std::env::temp_dir().join(format!("regolith-io-out-dir-{}-{name}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        d
    }

    fn owns(rel: &str) -> bool {
        matches!(rel, "a.bin" | "sub/b.bin" | "opts.json")
    }

    fn item_manifest(rel: &str) -> bool {
        rel == "sub/b.bin"
    }

    const SET: OutputSet<'static> = OutputSet {
        tool: "tool",
        manifests: &["first.json", "man.json"],
        item_manifest: &item_manifest,
        removed_last: &["opts.json"],
        owns: &owns,
    };

    fn put(dir: &Path, rel: &str, bytes: &[u8]) {
        let p = dir.join(rel);
        std::fs::create_dir_all(p.parent().unwrap()).unwrap();
        std::fs::write(p, bytes).unwrap();
    }

    #[test]
    fn missing_and_empty_folders_are_fresh() {
        let d = tmp("fresh");
        assert_eq!(scan(&d, &SET).unwrap(), Scan::default());
        prepare(&d, &SET, false).unwrap();
        assert!(d.is_dir());
        assert_eq!(scan(&d, &SET).unwrap(), Scan::default());
    }

    #[test]
    fn a_file_as_out_is_refused() {
        let d = tmp("file");
        std::fs::write(&d, b"x").unwrap();
        assert!(scan(&d, &SET).unwrap_err().contains("is a file"));
        std::fs::remove_file(&d).unwrap();
    }

    #[test]
    fn foreign_files_are_refused_naming_one_and_kept_under_force() {
        let d = tmp("foreign");
        put(&d, "a.bin", b"mine");
        put(&d, "notes.txt", b"theirs");
        put(&d, "sub/b.bin", b"mine");
        put(&d, "sub/deep/c.bin", b"theirs");
        let s = scan(&d, &SET).unwrap();
        assert_eq!(s.owned, ["a.bin", "sub/b.bin"]);
        assert_eq!(s.foreign, ["notes.txt", "sub/deep"]);
        let e = prepare(&d, &SET, false).unwrap_err();
        assert!(e.contains("notes.txt") && e.contains("--force"), "{e}");
        assert!(!e.contains('\n'));
        assert!(d.join("a.bin").exists(), "a refusal removes nothing");
        prepare(&d, &SET, true).unwrap();
        assert!(!d.join("a.bin").exists() && !d.join("sub/b.bin").exists());
        assert!(d.join("notes.txt").exists() && d.join("sub/deep/c.bin").exists());
    }

    #[test]
    fn files_listed_by_a_previous_manifest_and_temp_files_are_owned() {
        let d = tmp("listed");
        put(&d, "extra.dat", b"12345");
        put(&d, &format!("{TEMP_PREFIX}9-0-a.bin"), b"half");
        put(&d, "stray.dat", b"?");
        let m = json!({ "files": [file_entry(&d, "extra.dat").unwrap(), {"path": "../x"}] });
        put(&d, "man.json", m.to_string().as_bytes());
        let s = scan(&d, &SET).unwrap();
        assert_eq!(
            s.owned,
            [
                format!("{TEMP_PREFIX}9-0-a.bin"),
                "extra.dat".into(),
                "man.json".into()
            ]
        );
        assert_eq!(s.foreign, ["stray.dat"]);
    }

    #[test]
    fn clear_removes_manifests_first_and_the_record_last_and_honours_keep() {
        let d = tmp("order");
        put(&d, "a.bin", b"a");
        put(&d, "sub/b.bin", b"b");
        put(&d, "opts.json", b"{}");
        put(&d, "man.json", b"{}");
        let set = SET;
        let s = scan(&d, &set).unwrap();
        assert!(s.foreign.is_empty(), "{s:?}");
        clear(&d, &set, &s, &|r| r == "sub/b.bin").unwrap();
        assert!(!d.join("man.json").exists());
        assert!(!d.join("a.bin").exists() && !d.join("opts.json").exists());
        assert!(d.join("sub/b.bin").exists());
    }

    #[test]
    fn retire_manifest_removes_only_it() {
        let d = tmp("retire");
        put(&d, "m.report.json", b"{}");
        put(&d, "m.rgm", b"blob");
        retire_manifest(&d.join("m.report.json")).unwrap();
        assert!(!d.join("m.report.json").exists() && d.join("m.rgm").exists());
        retire_manifest(&d.join("m.report.json")).unwrap();
    }

    #[test]
    fn entries_verify_length_and_crc() {
        let d = tmp("verify");
        put(&d, "a.bin", b"123456789");
        let e = file_entry(&d, "a.bin").unwrap();
        // CRC-32/IEEE check value of "123456789".
        assert_eq!(e["crc32"], "0xcbf43926");
        assert_eq!(e["bytes"], 9);
        verify_entry(&d, &e).unwrap();
        put(&d, "a.bin", b"123456780");
        assert!(verify_entry(&d, &e).unwrap_err().contains("CRC-32"));
        put(&d, "a.bin", b"1234");
        assert!(verify_entry(&d, &e).is_err());
        std::fs::remove_file(d.join("a.bin")).unwrap();
        assert!(verify_entry(&d, &e).is_err());
        assert!(
            verify_entry(&d, &json!({"path": "../a.bin", "bytes": 1, "crc32": "0x0"})).is_err()
        );
        let m = json!({ "files": [e] });
        assert!(verify_manifest(&d, &m).is_err());
    }
}
