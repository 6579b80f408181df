//! The files `regolith-quant` writes, checked before any work: the blob (`--out`), and
//! beside it `STEM.report.json` and `STEM.report.txt` (`STEM` is `--out` without its
//! extension). None may be an input (the `--onnx` file, or a file under `--calib` or
//! `--eval`), and no two may be the same file.

use std::path::{Path, PathBuf};

/// The three output paths of a job.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Outputs {
    /// The model blob.
    pub blob: PathBuf,
    /// The JSON report.
    pub report_json: PathBuf,
    /// The text report.
    pub report_txt: PathBuf,
}

impl Outputs {
    /// The outputs for `--out blob`.
    pub fn for_blob(blob: &Path) -> Self {
        let stem = blob.with_extension("");
        Outputs {
            blob: blob.to_path_buf(),
            report_json: stem.with_extension("report.json"),
            report_txt: stem.with_extension("report.txt"),
        }
    }

    /// Each output with the option or role that names it.
    fn named(&self) -> [(&'static str, &Path); 3] {
        [
            ("the blob (--out)", &self.blob),
            ("the JSON report", &self.report_json),
            ("the text report", &self.report_txt),
        ]
    }
}

/// `p` made absolute with symbolic links and `..` resolved, for an existing path or a file
/// that does not exist yet in an existing directory (as written, otherwise).
fn resolved(p: &Path) -> PathBuf {
    if let Ok(c) = p.canonicalize() {
        return c;
    }
    let parent = match p.parent() {
        Some(d) if !d.as_os_str().is_empty() => d.to_path_buf(),
        _ => PathBuf::from("."),
    };
    match (parent.canonicalize(), p.file_name()) {
        (Ok(d), Some(name)) => d.join(name),
        _ => p.to_path_buf(),
    }
}

/// Checks that the outputs of `--out blob` overwrite no input and do not collide:
/// `onnx` is the model file, `dirs` the input directories (`--calib`, `--eval`) with the
/// option names. The error is one line naming the paths.
pub fn check(blob: &Path, onnx: &Path, dirs: &[(&str, &Path)]) -> Result<Outputs, String> {
    let out = Outputs::for_blob(blob);
    let named = out.named();
    let onnx_r = resolved(onnx);
    let dirs_r: Vec<(&str, PathBuf)> = dirs.iter().map(|(n, d)| (*n, resolved(d))).collect();
    for (i, (what, p)) in named.iter().enumerate() {
        let r = resolved(p);
        if r == onnx_r {
            return Err(format!(
                "{what} {} would overwrite the --onnx model {}",
                p.display(),
                onnx.display()
            ));
        }
        for (opt, d) in &dirs_r {
            if r.starts_with(d) {
                return Err(format!(
                    "{what} {} would be written under the {opt} directory {}",
                    p.display(),
                    d.display()
                ));
            }
        }
        for (other, q) in &named[i + 1..] {
            if resolved(q) == r {
                return Err(format!(
                    "{what} and {other} would both be {} (choose an --out not ending in .report.json or .report.txt)",
                    p.display()
                ));
            }
        }
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reports_sit_beside_the_blob() {
        let o = Outputs::for_blob(Path::new("m/unet.rgm"));
        assert_eq!(o.report_json, Path::new("m/unet.report.json"));
        assert_eq!(o.report_txt, Path::new("m/unet.report.txt"));
    }

    #[test]
    fn collisions_and_inputs_are_refused() {
        let dir = std::env::temp_dir().join(format!("rq-outputs-{}", std::process::id()));
        let calib = dir.join("calib");
        std::fs::create_dir_all(&calib).unwrap();
        let onnx = dir.join("m.onnx");
        std::fs::write(&onnx, b"x").unwrap();
        let dirs = [("--calib", calib.as_path())];
        assert!(check(&dir.join("m.rgm"), &onnx, &dirs).is_ok());
        let e = check(&onnx, &onnx, &dirs).unwrap_err();
        assert!(e.contains("--onnx"), "{e}");
        // The same file by another spelling.
        let e = check(&dir.join("calib/../m.onnx"), &onnx, &dirs).unwrap_err();
        assert!(e.contains("--onnx"), "{e}");
        let e = check(&calib.join("a.png"), &onnx, &dirs).unwrap_err();
        assert!(e.contains("--calib"), "{e}");
        let e = check(&dir.join("m.report.json"), &onnx, &dirs).unwrap_err();
        assert!(e.contains("JSON report"), "{e}");
        let e = check(&dir.join("m.report.txt"), &onnx, &dirs).unwrap_err();
        assert!(e.contains("text report"), "{e}");
        // The reports of `--out m.onnx.rgm` are m.onnx.report.*: not the model.
        assert!(check(&dir.join("m.onnx.rgm"), &onnx, &dirs).is_ok());
        // A blob without extension whose report would be the model.
        let onnx2 = dir.join("n.report.json");
        std::fs::write(&onnx2, b"x").unwrap();
        let e = check(&dir.join("n"), &onnx2, &dirs).unwrap_err();
        assert!(e.contains("JSON report") && e.contains("--onnx"), "{e}");
        let _ = std::fs::remove_dir_all(&dir);
    }
}
