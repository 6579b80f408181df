//! `regolith dataset --shard K/N` and `--merge`: the shards of a set are disjoint, cover it, and
//! their frames and the merged folder are byte-identical to a whole run (but for timing.json),
//! whether the shards are rendered into folders of their own or started together on one folder;
//! bad shard values and shards that do not make a whole set are refused in one line.

mod common;
use common::tree;
use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::sync::OnceLock;

/// 7 frames, 2 per scene: 4 scenes, the last of one frame; 3 shards of 1, 1 and 2 scenes.
const SET: &[&str] = &[
    "--count",
    "7",
    "--size",
    "128",
    "--working",
    "32",
    "--frames-per-scene",
    "2",
    "--world-size-m",
    "12",
    "--quiet",
];

fn regolith(args: &[&str], out: &Path) -> Output {
    Command::new(env!("CARGO_BIN_EXE_regolith"))
        .arg("dataset")
        .args(SET)
        .args(["--seed", "9"])
        .args(args)
        .arg("--out")
        .arg(out)
        .output()
        .expect("runs")
}

fn ok(o: Output) {
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
}

/// Exit code 1 and one stderr line starting `error: ` that holds `needle`.
fn refused(o: Output, needle: &str) -> String {
    let err = String::from_utf8_lossy(&o.stderr).into_owned();
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert_eq!(err.lines().count(), 1, "not one line: {err}");
    assert!(
        err.starts_with("error: ") && err.contains(needle),
        "{err:?} lacks {needle:?}"
    );
    err
}

fn scratch(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("regolith-shards-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

fn without_timing(mut t: BTreeMap<String, Vec<u8>>) -> BTreeMap<String, Vec<u8>> {
    assert!(t.remove("timing.json").is_some(), "no timing.json");
    t
}

/// The set rendered whole, once.
fn whole() -> &'static BTreeMap<String, Vec<u8>> {
    static W: OnceLock<BTreeMap<String, Vec<u8>>> = OnceLock::new();
    W.get_or_init(|| {
        let d = scratch("whole");
        ok(regolith(&[], &d));
        without_timing(tree(&d))
    })
}

/// The frame indices whose meta a folder holds.
fn frames_in(t: &BTreeMap<String, Vec<u8>>) -> BTreeSet<usize> {
    t.keys()
        .filter_map(|k| k.strip_prefix("meta/")?.strip_suffix(".json")?.parse().ok())
        .collect()
}

#[test]
fn three_shard_folders_merge_into_the_whole_run() {
    let whole = whole();
    assert_eq!(frames_in(whole), (0..7).collect());
    let dirs: Vec<PathBuf> = (1..=3).map(|k| scratch(&format!("own-{k}"))).collect();
    let mut seen = BTreeSet::new();
    // Shard k's frames are those of its contiguous scene range (2 frames per scene).
    let expected: [BTreeSet<usize>; 3] = [(0..2).collect(), (2..4).collect(), (4..7).collect()];
    for (k, d) in dirs.iter().enumerate() {
        ok(regolith(&["--shard", &format!("{}/3", k + 1)], d));
        let t = tree(d);
        let frames = frames_in(&t);
        assert_eq!(frames, expected[k], "shard {}", k + 1);
        assert!(seen.is_disjoint(&frames));
        seen.extend(frames);
        for (rel, bytes) in &t {
            match rel.as_str() {
                "dataset.json" => assert_eq!(Some(bytes), whole.get(rel)),
                m if m == format!("shard_{}_of_3.json", k + 1) => {}
                _ => assert!(
                    whole.get(rel) == Some(bytes),
                    "shard {}: {rel} differs from the whole run's (or is not in it)",
                    k + 1
                ),
            }
        }
        for f in [
            "splits.json",
            "stats.json",
            "contact_sheet.png",
            "timing.json",
        ] {
            assert!(!t.contains_key(f), "shard {} wrote {f}", k + 1);
        }
    }
    assert_eq!(seen, frames_in(whole));

    let merged = scratch("own-merged");
    let mut args = vec!["--merge"];
    let names: Vec<String> = dirs.iter().map(|d| d.display().to_string()).collect();
    args.extend(names.iter().map(String::as_str));
    ok(regolith(&args, &merged));
    assert!(
        without_timing(tree(&merged)) == *whole,
        "merged folder differs"
    );
    // The shard folders are left as they were.
    for (k, d) in dirs.iter().enumerate() {
        assert!(d.join(format!("shard_{}_of_3.json", k + 1)).is_file());
    }
}

#[test]
fn shards_started_together_on_one_folder_finalise_into_the_whole_run() {
    let d = scratch("shared");
    let children: Vec<_> = (1..=3)
        .map(|k| {
            Command::new(env!("CARGO_BIN_EXE_regolith"))
                .arg("dataset")
                .args(SET)
                .args([
                    "--seed",
                    "9",
                    "--workers",
                    "1",
                    "--shard",
                    &format!("{k}/3"),
                    "--out",
                ])
                .arg(&d)
                .stderr(std::process::Stdio::null())
                .spawn()
                .expect("starts")
        })
        .collect();
    for mut c in children {
        assert!(c.wait().unwrap().success());
    }
    let t = tree(&d);
    for k in 1..=3 {
        assert!(t.contains_key(&format!("shard_{k}_of_3.json")));
    }
    assert!(!t.contains_key("stats.json"));
    ok(regolith(&["--merge"], &d));
    let t = without_timing(tree(&d));
    assert!(
        t == *whole(),
        "differs: {:?}",
        t.keys()
            .filter(|k| whole().get(*k) != t.get(*k))
            .chain(whole().keys().filter(|k| !t.contains_key(*k)))
            .collect::<Vec<_>>()
    );
}

#[test]
fn merge_refuses_sets_that_are_not_whole() {
    let dirs: Vec<PathBuf> = (1..=3).map(|k| scratch(&format!("bad-{k}"))).collect();
    for (k, d) in dirs.iter().enumerate() {
        ok(regolith(&["--shard", &format!("{}/3", k + 1)], d));
    }
    let s = |d: &PathBuf| d.display().to_string();
    let (a, b, c) = (s(&dirs[0]), s(&dirs[1]), s(&dirs[2]));
    let out = scratch("bad-out");

    refused(regolith(&["--merge", &a, &c], &out), "shard 2/3 is missing");
    refused(
        regolith(&["--merge", &a, &a, &b, &c], &out),
        "in two folders",
    );
    // Other options than the shards'.
    let other = Command::new(env!("CARGO_BIN_EXE_regolith"))
        .arg("dataset")
        .args(SET)
        .args(["--seed", "10", "--merge", &a, &b, &c, "--out"])
        .arg(&out)
        .output()
        .unwrap();
    refused(other, "seed 9 there, 10 asked");
    // A frame changed after its shard finished.
    let rgb = dirs[1].join("rgb/0003.png");
    let mut bytes = std::fs::read(&rgb).unwrap();
    let last = bytes.len() - 1;
    bytes[last] ^= 1;
    std::fs::write(&rgb, &bytes).unwrap();
    refused(regolith(&["--merge", &a, &b, &c], &out), "frame 0003");
    // Rendering the shard again repairs it.
    ok(regolith(&["--shard", "2/3"], &dirs[1]));
    ok(regolith(&["--merge", &a, &b, &c], &out));
    assert!(without_timing(tree(&out)) == *whole());
}

#[test]
fn bad_shard_values_are_refused_in_one_line() {
    for (v, needle) in [
        ("0/3", "K must be 1..=3"),
        ("4/3", "K must be 1..=3"),
        ("1/0", "N must be 1..=4"),
        ("1/5", "N must be 1..=4, the number of scenes"),
        ("a/b", "expected K/N"),
        ("1/3/3", "expected K/N"),
        ("01/3", "expected K/N"),
        ("", "expected K/N"),
    ] {
        let out = scratch("refused");
        refused(regolith(&["--shard", v], &out), needle);
        assert!(!out.exists(), "--shard {v:?} created --out");
    }
    // N above the frame count (2 frames, one per scene).
    let out = scratch("refused-count");
    let o = Command::new(env!("CARGO_BIN_EXE_regolith"))
        .args([
            "dataset",
            "--count",
            "2",
            "--frames-per-scene",
            "1",
            "--shard",
            "3/3",
            "--out",
        ])
        .arg(&out)
        .output()
        .unwrap();
    refused(o, "N must be 1..=2");
    assert!(!out.exists());
}
