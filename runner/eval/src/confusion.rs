//! Confusion matrices accumulated over every labelled pixel of every frame, and the metrics
//! read from them (so a metric is over all pixels, never a mean of per-frame metrics).
//!
//! Rows are the true class, columns the predicted one. Pixels labelled 255 (no label) are not
//! counted. IoU of class `k` is `TP / (TP + FP + FN)`; a class absent
//! from both truth and prediction has no IoU (`None`, `null` in JSON) and is left out of the
//! mean IoU.

use regolith_core::appearance_cost::NO_LABEL;
use serde_json::{json, Value};

/// A `classes x classes` confusion matrix.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Confusion {
    classes: usize,
    /// Row-major, `counts[truth * classes + predicted]`.
    counts: Vec<u64>,
}

impl Confusion {
    /// An empty matrix.
    pub fn new(classes: usize) -> Confusion {
        Confusion {
            classes,
            counts: vec![0; classes * classes],
        }
    }

    /// A matrix from rows (truth) of predicted counts; `None` unless square.
    pub fn from_rows(rows: &[Vec<u64>]) -> Option<Confusion> {
        let n = rows.len();
        if rows.iter().any(|r| r.len() != n) {
            return None;
        }
        Some(Confusion {
            classes: n,
            counts: rows.concat(),
        })
    }

    /// Class count.
    pub fn classes(&self) -> usize {
        self.classes
    }

    /// Pixels of true class `t` predicted as `p`.
    pub fn get(&self, t: usize, p: usize) -> u64 {
        self.counts[t * self.classes + p]
    }

    /// Counts one frame: `truth` and `predicted` per pixel, same length. Pixels labelled
    /// [`NO_LABEL`] are skipped; any other label outside the classes, or a prediction outside
    /// them, is an error (nothing is counted then).
    pub fn add(&mut self, truth: &[u8], predicted: &[u8]) -> Result<(), String> {
        if truth.len() != predicted.len() {
            return Err(format!(
                "{} labels against {} predictions",
                truth.len(),
                predicted.len()
            ));
        }
        let n = self.classes;
        for (i, (&t, &p)) in truth.iter().zip(predicted).enumerate() {
            if t != NO_LABEL && t as usize >= n {
                return Err(format!(
                    "pixel {i} is labelled {t}: labels are 0..={} or {NO_LABEL} (none)",
                    n - 1
                ));
            }
            if p as usize >= n {
                return Err(format!(
                    "pixel {i}: predicted class {p} outside the task's {n} classes"
                ));
            }
        }
        for (&t, &p) in truth.iter().zip(predicted) {
            if t != NO_LABEL {
                self.counts[t as usize * n + p as usize] += 1;
            }
        }
        Ok(())
    }

    /// Labelled pixels counted.
    pub fn total(&self) -> u64 {
        self.counts.iter().sum()
    }

    /// Correct pixels over labelled pixels; `None` with no labelled pixel.
    pub fn pixel_accuracy(&self) -> Option<f64> {
        let total = self.total();
        let right: u64 = (0..self.classes).map(|k| self.get(k, k)).sum();
        (total > 0).then(|| right as f64 / total as f64)
    }

    /// IoU per class (`None`: absent from truth and prediction).
    pub fn iou(&self) -> Vec<Option<f64>> {
        (0..self.classes)
            .map(|k| {
                let tp = self.get(k, k);
                let row: u64 = (0..self.classes).map(|p| self.get(k, p)).sum();
                let col: u64 = (0..self.classes).map(|t| self.get(t, k)).sum();
                let union = row + col - tp;
                (union > 0).then(|| tp as f64 / union as f64)
            })
            .collect()
    }

    /// Mean of the defined IoUs; `None` if none is defined.
    pub fn mean_iou(&self) -> Option<f64> {
        let defined: Vec<f64> = self.iou().into_iter().flatten().collect();
        (!defined.is_empty()).then(|| defined.iter().sum::<f64>() / defined.len() as f64)
    }

    /// Rows as nested arrays.
    pub fn rows(&self) -> Vec<Vec<u64>> {
        self.counts
            .chunks(self.classes.max(1))
            .map(<[u64]>::to_vec)
            .collect()
    }

    /// `{"miou", "pixel_accuracy", "iou": {name: ..}, "confusion", "labelled_pixels"}`.
    pub fn to_json(&self, names: &[&str]) -> Value {
        let iou: serde_json::Map<String, Value> = names
            .iter()
            .zip(self.iou())
            .map(|(n, v)| (n.to_string(), json!(v)))
            .collect();
        json!({
            "miou": self.mean_iou(),
            "pixel_accuracy": self.pixel_accuracy(),
            "iou": iou,
            "confusion": self.rows(),
            "labelled_pixels": self.total(),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn close(a: Option<f64>, b: f64) -> bool {
        a.is_some_and(|a| (a - b).abs() < 1e-12)
    }

    #[test]
    fn metrics_of_a_hand_made_matrix() {
        // truth \ predicted
        //   0: 5 1 0
        //   1: 2 3 0
        //   2: 0 0 0      (class 2 never true and never predicted)
        let m = Confusion::from_rows(&[vec![5, 1, 0], vec![2, 3, 0], vec![0, 0, 0]]).unwrap();
        assert_eq!(m.total(), 11);
        // (5 + 3) / 11
        assert!(close(m.pixel_accuracy(), 8.0 / 11.0));
        let iou = m.iou();
        // class 0: TP 5, row 6, column 7 -> 5 / (6 + 7 - 5) = 5/8
        assert!(close(iou[0], 5.0 / 8.0));
        // class 1: TP 3, row 5, column 4 -> 3 / 6
        assert!(close(iou[1], 0.5));
        assert_eq!(iou[2], None);
        // mean over the two defined classes only
        assert!(close(m.mean_iou(), (5.0 / 8.0 + 0.5) / 2.0));
    }

    #[test]
    fn a_class_predicted_but_never_true_has_iou_zero() {
        let m = Confusion::from_rows(&[vec![4, 2], vec![0, 0]]).unwrap();
        let iou = m.iou();
        // class 0: 4 / (6 + 4 - 4) = 2/3; class 1: 0 / (0 + 2 - 0) = 0
        assert!(close(iou[0], 2.0 / 3.0));
        assert!(close(iou[1], 0.0));
        assert!(close(m.mean_iou(), 1.0 / 3.0));
    }

    #[test]
    fn accumulation_skips_unlabelled_pixels_and_refuses_foreign_classes() {
        let mut m = Confusion::new(4);
        m.add(&[0, 1, 255, 3, 3], &[0, 2, 1, 3, 0]).unwrap();
        m.add(&[2], &[2]).unwrap();
        assert_eq!(
            m.rows(),
            vec![
                vec![1, 0, 0, 0],
                vec![0, 0, 1, 0],
                vec![0, 0, 1, 0],
                vec![1, 0, 0, 1]
            ]
        );
        let before = m.clone();
        assert!(m.add(&[0], &[4]).is_err());
        assert!(m.add(&[0, 1], &[0]).is_err());
        // A label that is neither a class nor 255 is refused, and nothing of the frame counted.
        assert!(m.add(&[0, 7], &[0, 0]).is_err());
        assert_eq!(m, before);
        // An all-unlabelled frame defines nothing.
        let mut e = Confusion::new(4);
        e.add(&[255, 255], &[0, 1]).unwrap();
        assert_eq!(e.pixel_accuracy(), None);
        assert_eq!(e.mean_iou(), None);
    }

    #[test]
    fn json_names_classes_and_writes_null_for_undefined_iou() {
        let m = Confusion::from_rows(&[vec![2, 0], vec![0, 0]]).unwrap();
        let v = m.to_json(&["a", "b"]);
        assert_eq!(v["iou"]["a"], json!(1.0));
        assert_eq!(v["iou"]["b"], Value::Null);
        assert_eq!(v["miou"], json!(1.0));
        assert_eq!(v["confusion"], json!([[2, 0], [0, 0]]));
    }
}
