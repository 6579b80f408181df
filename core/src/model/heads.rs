//! A model's heads: the last 1..=[`MAX_HEADS`] layers, each reading a channel window of the
//! output tensor and naming the task its classes belong to.
//!
//! One head may read any non-empty window of the output's channels (the single-task case,
//! usually all of them). Several heads split the output: their windows are in channel
//! order, do not overlap and together cover every channel, and no task other than
//! [`HeadTask::Unspecified`] appears twice. A multitask network is then one shared body
//! with, say, semantic classes in channels 0-3 and roughness levels in 4-7.

/// Most heads in a model.
pub const MAX_HEADS: usize = 2;

/// What a head's classes mean.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum HeadTask {
    /// Not stated (a model from before tasks were recorded, or a test model).
    #[default]
    Unspecified,
    /// Terrain classes: soil, bedrock, sand, big rock.
    Semantic,
    /// Roughness levels LV0-LV3.
    Roughness,
}

impl HeadTask {
    /// Every task, in code order.
    pub const ALL: [HeadTask; 3] = [
        HeadTask::Unspecified,
        HeadTask::Semantic,
        HeadTask::Roughness,
    ];

    /// The task code stored in the layer table (the inverse of [`HeadTask::from_code`]).
    pub const fn code(self) -> u8 {
        match self {
            HeadTask::Unspecified => 0,
            HeadTask::Semantic => 1,
            HeadTask::Roughness => 2,
        }
    }

    /// The task of a stored code; [`HeadFault::Task`] for an unknown one.
    pub const fn from_code(code: u32) -> Result<HeadTask, HeadFault> {
        match code {
            0 => Ok(HeadTask::Unspecified),
            1 => Ok(HeadTask::Semantic),
            2 => Ok(HeadTask::Roughness),
            _ => Err(HeadFault::Task(code)),
        }
    }

    /// The task's name as the model tools write it (`unspecified`, `semantic`, `roughness`).
    pub const fn name(self) -> &'static str {
        match self {
            HeadTask::Unspecified => "unspecified",
            HeadTask::Semantic => "semantic",
            HeadTask::Roughness => "roughness",
        }
    }

    /// The task called `name` (exactly as [`HeadTask::name`] writes it).
    pub fn from_name(name: &str) -> Option<HeadTask> {
        HeadTask::ALL.into_iter().find(|t| t.name() == name)
    }
}

impl core::fmt::Display for HeadTask {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str(self.name())
    }
}

/// One head of a validated model: its task and its window of the output tensor's channels.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct HeadInfo {
    /// What the classes mean.
    pub task: HeadTask,
    /// The window's first channel in the output tensor.
    pub first_channel: usize,
    /// The window's channel count: the head's classes.
    pub classes: usize,
}

impl HeadInfo {
    /// The window of a Head entry's stored fields over an output of `channels` channels:
    /// first channel 0 with 0 classes is the stored form of "all channels".
    pub const fn resolve(task: HeadTask, first: u16, classes: u16, channels: usize) -> Self {
        let classes = if first == 0 && classes == 0 {
            channels
        } else {
            classes as usize
        };
        HeadInfo {
            task,
            first_channel: first as usize,
            classes,
        }
    }

    /// One past the window's last channel.
    pub const fn end(&self) -> usize {
        self.first_channel + self.classes
    }

    /// Checks the window against an output of `channels` channels: non-empty and inside.
    pub const fn check_window(&self, channels: usize) -> Result<(), HeadFault> {
        if self.classes == 0 {
            return Err(HeadFault::Empty);
        }
        if self.end() > channels {
            return Err(HeadFault::Outside);
        }
        Ok(())
    }

    /// Checks head `next` following head `self` in a multi-head model: in channel order,
    /// no overlap, no gap, and not a repeated stated task (`seen` holds the tasks before).
    pub fn check_follows(&self, next: &HeadInfo, seen: &[HeadTask]) -> Result<(), HeadFault> {
        if next.first_channel < self.first_channel {
            return Err(HeadFault::Order);
        }
        if next.first_channel < self.end() {
            return Err(HeadFault::Overlap);
        }
        if next.first_channel > self.end() {
            return Err(HeadFault::Gap);
        }
        if next.task != HeadTask::Unspecified && seen.contains(&next.task) {
            return Err(HeadFault::RepeatedTask(next.task));
        }
        Ok(())
    }
}

/// What is wrong with a head.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum HeadFault {
    /// Unknown task code (its value).
    Task(u32),
    /// The window has no channels.
    Empty,
    /// The window reaches past the output tensor's channels.
    Outside,
    /// More than [`MAX_HEADS`] heads.
    TooMany,
    /// The window starts before the previous head's.
    Order,
    /// The window overlaps the previous head's.
    Overlap,
    /// The heads of a multi-head model leave channels uncovered (before, between or after).
    Gap,
    /// A stated task already has a head.
    RepeatedTask(HeadTask),
}

impl core::fmt::Display for HeadFault {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            HeadFault::Task(code) => write!(
                f,
                "unknown head task code {code} (0 unspecified, 1 semantic, 2 roughness)"
            ),
            HeadFault::Empty => write!(f, "the head's channel window is empty"),
            HeadFault::Outside => write!(
                f,
                "the head's channel window reaches past the output tensor's channels"
            ),
            HeadFault::TooMany => write!(f, "more than {MAX_HEADS} heads"),
            HeadFault::Order => write!(
                f,
                "the head's channel window starts before the previous head's"
            ),
            HeadFault::Overlap => {
                write!(f, "the head's channel window overlaps the previous head's")
            }
            HeadFault::Gap => write!(
                f,
                "the heads' channel windows do not cover the output tensor's channels"
            ),
            HeadFault::RepeatedTask(t) => write!(f, "a second head for task {t}"),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn h(task: HeadTask, first: usize, classes: usize) -> HeadInfo {
        HeadInfo {
            task,
            first_channel: first,
            classes,
        }
    }

    #[test]
    fn task_codes_and_names_are_bijections() {
        for (i, t) in HeadTask::ALL.iter().enumerate() {
            assert_eq!(t.code() as usize, i);
            assert_eq!(HeadTask::from_code(t.code() as u32), Ok(*t));
            assert_eq!(HeadTask::from_name(t.name()), Some(*t));
        }
        assert_eq!(HeadTask::from_code(3), Err(HeadFault::Task(3)));
        assert_eq!(
            HeadTask::from_code(u32::MAX),
            Err(HeadFault::Task(u32::MAX))
        );
        assert_eq!(HeadTask::from_name("Semantic"), None);
        assert_eq!(HeadTask::from_name("depth"), None);
        assert_eq!(HeadTask::from_name(""), None);
    }

    #[test]
    fn zero_window_means_all_channels() {
        let u = HeadTask::Unspecified;
        assert_eq!(HeadInfo::resolve(u, 0, 0, 6), h(u, 0, 6));
        assert_eq!(HeadInfo::resolve(u, 0, 4, 6), h(u, 0, 4));
        // A zero count with a non-zero start stays empty (and is refused).
        assert_eq!(HeadInfo::resolve(u, 2, 0, 6), h(u, 2, 0));
        assert_eq!(
            HeadInfo::resolve(u, 2, 0, 6).check_window(6),
            Err(HeadFault::Empty)
        );
    }

    #[test]
    fn window_faults() {
        let u = HeadTask::Unspecified;
        assert_eq!(h(u, 0, 8).check_window(8), Ok(()));
        assert_eq!(h(u, 4, 4).check_window(8), Ok(()));
        assert_eq!(h(u, 7, 1).check_window(8), Ok(()));
        assert_eq!(h(u, 3, 0).check_window(8), Err(HeadFault::Empty));
        assert_eq!(h(u, 0, 9).check_window(8), Err(HeadFault::Outside));
        assert_eq!(h(u, 5, 4).check_window(8), Err(HeadFault::Outside));
        assert_eq!(h(u, 8, 1).check_window(8), Err(HeadFault::Outside));
    }

    #[test]
    fn follow_faults() {
        let (s, r, u) = (
            HeadTask::Semantic,
            HeadTask::Roughness,
            HeadTask::Unspecified,
        );
        let a = h(s, 0, 4);
        assert_eq!(a.check_follows(&h(r, 4, 4), &[s]), Ok(()));
        assert_eq!(a.check_follows(&h(r, 3, 5), &[s]), Err(HeadFault::Overlap));
        assert_eq!(a.check_follows(&h(r, 0, 4), &[s]), Err(HeadFault::Overlap));
        assert_eq!(a.check_follows(&h(r, 5, 3), &[s]), Err(HeadFault::Gap));
        assert_eq!(
            h(s, 4, 4).check_follows(&h(r, 0, 4), &[s]),
            Err(HeadFault::Order)
        );
        assert_eq!(
            a.check_follows(&h(s, 4, 4), &[s]),
            Err(HeadFault::RepeatedTask(s))
        );
        // Unstated tasks may repeat.
        assert_eq!(h(u, 0, 4).check_follows(&h(u, 4, 4), &[u]), Ok(()));
    }

    #[test]
    fn faults_display_what_is_wrong() {
        use core::fmt::Write;
        struct Buf([u8; 128], usize);
        impl Write for Buf {
            fn write_str(&mut self, s: &str) -> core::fmt::Result {
                let end = self.1 + s.len();
                self.0
                    .get_mut(self.1..end)
                    .ok_or(core::fmt::Error)?
                    .copy_from_slice(s.as_bytes());
                self.1 = end;
                Ok(())
            }
        }
        let cases: [(HeadFault, &str); 8] = [
            (HeadFault::Task(7), "code 7"),
            (HeadFault::Empty, "empty"),
            (HeadFault::Outside, "past"),
            (HeadFault::TooMany, "more than 2 heads"),
            (HeadFault::Order, "starts before"),
            (HeadFault::Overlap, "overlaps"),
            (HeadFault::Gap, "do not cover"),
            (
                HeadFault::RepeatedTask(HeadTask::Roughness),
                "task roughness",
            ),
        ];
        for (fault, want) in cases {
            let mut b = Buf([0; 128], 0);
            write!(b, "{fault}").unwrap();
            let s = core::str::from_utf8(&b.0[..b.1]).unwrap();
            assert!(s.contains(want), "{s:?} should contain {want:?}");
        }
    }
}
