//! Which heads a model has: the `regolith.heads` entry of the ONNX `metadata_props` (or the
//! `--heads` option), `task:channels` per head in channel order, e.g.
//! `semantic:4,roughness:4` for a multitask network whose 8 output channels are 4 semantic
//! then 4 roughness logits. A model without the entry has one head over all channels with
//! task "unspecified".

use regolith_core::model::layout::HeadRepr;
use regolith_core::model::{HeadInfo, HeadTask, MAX_HEADS};

/// The ONNX metadata key.
pub const METADATA_KEY: &str = "regolith.heads";

/// One head as declared: its task and channel count.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct HeadSpec {
    /// What the classes mean.
    pub task: HeadTask,
    /// Channels (classes) of its window.
    pub classes: usize,
}

/// Parses `task:channels[,task:channels]`: tasks `semantic` or `roughness`, counts >= 1, at
/// most [`MAX_HEADS`] heads, no task twice. Errors name the offending entry.
pub fn parse(s: &str) -> Result<Vec<HeadSpec>, String> {
    let mut out: Vec<HeadSpec> = Vec::new();
    for entry in s.split(',') {
        let entry = entry.trim();
        let (task, n) = entry.split_once(':').ok_or_else(|| {
            format!("heads entry '{entry}' is not task:channels (e.g. semantic:4)")
        })?;
        let task = match HeadTask::from_name(task.trim()) {
            Some(t) if t != HeadTask::Unspecified => t,
            _ => {
                return Err(format!(
                    "heads entry '{entry}': unknown task '{}' (semantic or roughness)",
                    task.trim()
                ))
            }
        };
        let classes: usize = n.trim().parse().ok().filter(|&c| c >= 1).ok_or_else(|| {
            format!(
                "heads entry '{entry}': channel count '{}' is not a positive integer",
                n.trim()
            )
        })?;
        if out.iter().any(|h| h.task == task) {
            return Err(format!("heads entry '{entry}': task {task} given twice"));
        }
        out.push(HeadSpec { task, classes });
    }
    if out.len() > MAX_HEADS {
        return Err(format!(
            "heads '{s}': {} heads, the core runs at most {MAX_HEADS}",
            out.len()
        ));
    }
    Ok(out)
}

/// The windows of `specs` over an output of `channels` channels (their counts must sum to
/// it); no specs: one unspecified head over all channels.
pub fn windows(specs: &[HeadSpec], channels: usize) -> Result<Vec<HeadInfo>, String> {
    if specs.is_empty() {
        return Ok(vec![HeadInfo {
            task: HeadTask::Unspecified,
            first_channel: 0,
            classes: channels,
        }]);
    }
    let total: usize = specs.iter().map(|h| h.classes).sum();
    if total != channels {
        let list: Vec<String> = specs
            .iter()
            .map(|h| format!("{}:{}", h.task, h.classes))
            .collect();
        return Err(format!(
            "heads {} declare {total} channels, the model's output has {channels}",
            list.join(",")
        ));
    }
    let mut first = 0;
    Ok(specs
        .iter()
        .map(|h| {
            let w = HeadInfo {
                task: h.task,
                first_channel: first,
                classes: h.classes,
            };
            first += h.classes;
            w
        })
        .collect())
}

/// A window as a Head entry stores it: the unspecified head over all channels as all zeros
/// (the form every single-head blob has), anything else explicitly.
pub fn repr(w: &HeadInfo, channels: usize) -> Result<HeadRepr, String> {
    if w.task == HeadTask::Unspecified && w.first_channel == 0 && w.classes == channels {
        return Ok(HeadRepr::default());
    }
    let u16_of = |v: usize, what: &str| {
        u16::try_from(v).map_err(|_| format!("head {what} {v} does not fit the blob's u16"))
    };
    Ok(HeadRepr {
        task: w.task,
        first_channel: u16_of(w.first_channel, "first channel")?,
        classes: u16_of(w.classes, "channel count")?,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_the_contract_forms() {
        let s = HeadSpec {
            task: HeadTask::Semantic,
            classes: 4,
        };
        let r = HeadSpec {
            task: HeadTask::Roughness,
            classes: 4,
        };
        assert_eq!(parse("semantic:4"), Ok(vec![s]));
        assert_eq!(parse("roughness:4"), Ok(vec![r]));
        assert_eq!(parse("semantic:4,roughness:4"), Ok(vec![s, r]));
        assert_eq!(parse(" roughness:4 , semantic:4 "), Ok(vec![r, s]));
    }

    #[test]
    fn refuses_with_the_entry_named() {
        let e = parse("semantic:4,depth:4").unwrap_err();
        assert!(e.contains("unknown task 'depth'"), "{e}");
        let e = parse("unspecified:4").unwrap_err();
        assert!(e.contains("unknown task 'unspecified'"), "{e}");
        let e = parse("semantic").unwrap_err();
        assert!(e.contains("'semantic' is not task:channels"), "{e}");
        let e = parse("semantic:0").unwrap_err();
        assert!(e.contains("'0' is not a positive integer"), "{e}");
        let e = parse("semantic:x").unwrap_err();
        assert!(e.contains("'x'"), "{e}");
        let e = parse("semantic:4,semantic:4").unwrap_err();
        assert!(e.contains("given twice"), "{e}");
        assert!(parse("").is_err());
        assert!(parse("semantic:2,roughness:2,semantic:2").is_err());
    }

    #[test]
    fn windows_tile_the_output_in_order() {
        let specs = parse("semantic:4,roughness:3").unwrap();
        let w = windows(&specs, 7).unwrap();
        assert_eq!(
            w,
            vec![
                HeadInfo {
                    task: HeadTask::Semantic,
                    first_channel: 0,
                    classes: 4
                },
                HeadInfo {
                    task: HeadTask::Roughness,
                    first_channel: 4,
                    classes: 3
                },
            ]
        );
        let e = windows(&specs, 8).unwrap_err();
        assert!(
            e.contains("declare 7 channels") && e.contains("has 8"),
            "{e}"
        );
        let all = windows(&[], 5).unwrap();
        assert_eq!(all.len(), 1);
        assert_eq!((all[0].first_channel, all[0].classes), (0, 5));
        assert_eq!(repr(&all[0], 5), Ok(HeadRepr::default()));
        let r = repr(&w[1], 7).unwrap();
        assert_eq!(
            (r.task, r.first_channel, r.classes),
            (HeadTask::Roughness, 4, 3)
        );
    }
}
