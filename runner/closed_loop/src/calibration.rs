//! What each perception layer says about each kind of true terrain: the data behind the
//! fusion defaults and the veto thresholds.
//!
//! During a traverse every layer of the pipeline (c_sem, c_rough, c_A, c_G, c_H) is also
//! folded into its own world map (newest view wins, no hold). At the end each seen world
//! cell is classed by the truth at its centre (big rock, steep ground, sand, soil, bedrock:
//! the hazard order of [`crate::truth`]) and counted in a histogram of its cost per layer.
//! Histograms add, so the summary of merged shards equals one run's.

use crate::truth::{Hazard, Truth};
use regolith_core::cost::Cost;
use regolith_core::global_map::GlobalMapConfig;
use serde_json::{json, Map, Value};

/// Cost bins: `floor(cost * 40)`, so bin 40 holds exactly 1.0.
pub const BINS: usize = 41;

/// Truth classes of a world cell, report order.
pub const CLASSES: [&str; 5] = ["soil", "bedrock", "sand", "big_rock", "steep"];

/// The truth class at a point: the hazard there, else the semantic label (soil or bedrock).
pub fn class_at(truth: &dyn Truth, x: f64, y: f64) -> usize {
    match truth.hazard_at(x, y) {
        Some(Hazard::BigRock) => 3,
        Some(Hazard::Slope) => 4,
        Some(Hazard::Sand) => 2,
        None => usize::from(truth.semantic_at(x, y) == 1),
    }
}

fn bin(c: Cost) -> usize {
    (c.0 as usize * 40 / Cost::ONE.0 as usize).min(BINS - 1)
}

/// `{layer: {class: [count per bin]}}` of the known cells of each layer's world map.
pub fn histograms(truth: &dyn Truth, map: &GlobalMapConfig, layers: &[(&str, &[Cost])]) -> Value {
    let classes: Vec<usize> = (0..map.cells())
        .map(|i| {
            let (x, y) = map.cell_centre(i as u32);
            class_at(truth, x as f64 / 1000.0, y as f64 / 1000.0)
        })
        .collect();
    let mut out = Map::new();
    for (name, costs) in layers {
        let mut h = vec![[0u64; BINS]; CLASSES.len()];
        for (&c, &k) in costs.iter().zip(&classes) {
            if c.is_known() {
                h[k][bin(c)] += 1;
            }
        }
        let per: Map<String, Value> = CLASSES
            .iter()
            .zip(h)
            .map(|(n, b)| (n.to_string(), json!(b.to_vec())))
            .collect();
        out.insert(name.to_string(), Value::Object(per));
    }
    Value::Object(out)
}

/// Adds histograms of the same shape (the scenes of a run).
pub fn add(into: &mut Value, other: &Value) {
    let Some(o) = other.as_object() else { return };
    for (layer, per) in o {
        let Some(per) = per.as_object() else { continue };
        for (class, bins) in per {
            let slot = &mut into[layer][class];
            if !slot.is_array() {
                *slot = json!(vec![0u64; BINS]);
            }
            if let (Some(dst), Some(src)) = (slot.as_array_mut(), bins.as_array()) {
                for (d, s) in dst.iter_mut().zip(src) {
                    *d = json!(d.as_u64().unwrap_or(0) + s.as_u64().unwrap_or(0));
                }
            }
        }
    }
}

/// Per layer and class: cells, mean and quantiles (bin centres, 0.025 wide) and the share of
/// cells at or above each of a few thresholds.
pub fn describe(h: &Value) -> Value {
    let thresholds = [0.3, 0.4, 0.45, 0.5, 0.6, 0.75, 0.9];
    let mut out = Map::new();
    let Some(layers) = h.as_object() else {
        return Value::Null;
    };
    for (layer, per) in layers {
        let mut m = Map::new();
        for class in CLASSES {
            let bins: Vec<u64> = per[class]
                .as_array()
                .map(|a| a.iter().map(|v| v.as_u64().unwrap_or(0)).collect())
                .unwrap_or_default();
            let n: u64 = bins.iter().sum();
            if n == 0 {
                m.insert(class.into(), json!({"cells": 0}));
                continue;
            }
            let centre = |b: usize| (b as f64 + 0.5).min(40.0) / 40.0;
            let mean = bins
                .iter()
                .enumerate()
                .map(|(b, &c)| c as f64 * centre(b))
                .sum::<f64>()
                / n as f64;
            let quantile = |q: f64| {
                let want = (q * n as f64).ceil().max(1.0) as u64;
                let mut acc = 0;
                for (b, &c) in bins.iter().enumerate() {
                    acc += c;
                    if acc >= want {
                        return centre(b);
                    }
                }
                1.0
            };
            let above: Map<String, Value> = thresholds
                .iter()
                .map(|&t| {
                    let from = (t * 40.0f64).round() as usize;
                    let k: u64 = bins[from.min(BINS)..].iter().sum();
                    (format!("{t}"), json!(k as f64 / n as f64))
                })
                .collect();
            m.insert(
                class.into(),
                json!({"cells": n, "mean": mean, "p10": quantile(0.1), "p50": quantile(0.5),
                       "p90": quantile(0.9), "share_at_or_above": above}),
            );
        }
        out.insert(layer.clone(), Value::Object(m));
    }
    Value::Object(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bins_cover_zero_to_one_with_one_alone_in_the_last() {
        assert_eq!(bin(Cost::ZERO), 0);
        assert_eq!(bin(Cost(819)), 0); // 0.02499
        assert_eq!(bin(Cost(820)), 1); // 0.02502
        assert_eq!(bin(Cost(32767)), 39);
        assert_eq!(bin(Cost::ONE), 40);
    }

    #[test]
    fn added_histograms_describe_like_their_union() {
        let mut a = json!({"c_sem": {"sand": {}}});
        a["c_sem"]["sand"] = json!((0..BINS).map(|b| u64::from(b == 20)).collect::<Vec<_>>());
        let b = a.clone();
        let mut sum = json!({});
        add(&mut sum, &a);
        add(&mut sum, &b);
        assert_eq!(sum["c_sem"]["sand"][20], 2);
        let d = describe(&sum);
        assert_eq!(d["c_sem"]["sand"]["cells"], 2);
        // Both cells in bin 20 = [0.5, 0.525): mean and median at its centre.
        assert_eq!(d["c_sem"]["sand"]["p50"], 0.5125);
        assert_eq!(d["c_sem"]["sand"]["share_at_or_above"]["0.5"], 1.0);
        assert_eq!(d["c_sem"]["sand"]["share_at_or_above"]["0.6"], 0.0);
        assert_eq!(d["c_sem"]["soil"]["cells"], 0);
    }
}
