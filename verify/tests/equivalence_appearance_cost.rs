//! The per-pixel appearance cost against the `f64` reference `1 - r c`.
//!
//! - `appearance_costs` within half an LSB of `1 - r c` for random tables (1..=256 classes,
//!   Q15 values including 0 and 1.0) and confidences in `[0, 32768]`; exact ties round up.
//! - `label_costs` equals `1 - r` rounded (confidence 1.0), UNKNOWN for label 255.
//! - `c_A = fuse_maps(c_sem, c_rough)` within 1 LSB of `w_S (1 - r_S c_S) + w_R (1 - r_R c_R)`.

use proptest::prelude::*;
mod common;
use common::run;
use regolith_core::appearance_cost::{
    appearance_costs, label_costs, ReductionTable, MAX_CLASSES, NO_LABEL,
};
use regolith_core::cost::Cost;
use regolith_core::fusion::{fuse_maps, UnknownPolicy, Weights};
use regolith_verify::reference::{appearance_cost_f64, COST_ONE};

fn q15() -> impl Strategy<Value = u16> {
    prop_oneof![3 => 0u16..=32768, 1 => Just(0u16), 1 => Just(32768u16), 1 => 16380u16..=16390]
}

/// A table and pixels whose classes are in it.
fn table_and_pixels() -> impl Strategy<Value = (Vec<u16>, Vec<(u8, u16)>)> {
    prop::collection::vec(q15(), 1..=MAX_CLASSES).prop_flat_map(|t| {
        let n = t.len();
        let px = prop::collection::vec(((0..n).prop_map(|c| c as u8), q15()), 0..200);
        (Just(t), px)
    })
}

#[test]
fn appearance_costs_are_within_half_an_lsb_of_the_real_cost() {
    run(
        "appearance_costs",
        2000,
        table_and_pixels(),
        |(values, px)| {
            let table = ReductionTable::new(&values).unwrap();
            let classes: Vec<u8> = px.iter().map(|p| p.0).collect();
            let conf: Vec<u16> = px.iter().map(|p| p.1).collect();
            let mut out = vec![Cost::UNKNOWN; px.len()];
            appearance_costs(&classes, &conf, &table, &mut out).unwrap();
            for (i, o) in out.iter().enumerate() {
                let r = values[classes[i] as usize] as f64 / COST_ONE;
                let c = conf[i] as f64 / COST_ONE;
                let want = appearance_cost_f64(r, c) * COST_ONE;
                let got = o.0 as f64;
                prop_assert!(o.is_known(), "pixel {i}: {o:?}");
                let err = got - want;
                // Half an LSB; a tie (err = -0.5 would be rounding down) must round up.
                prop_assert!(
                    (-0.5..=0.5).contains(&err) && err != -0.5,
                    "r {r} c {c}: got {got}, want {want}"
                );
            }
            Ok(())
        },
    );
}

#[test]
fn label_costs_are_one_minus_r() {
    run("label_costs", 1000, table_and_pixels(), |(values, px)| {
        let table = ReductionTable::new(&values).unwrap();
        // Every tenth pixel unlabelled (with 256 classes, class 255 also reads as no label).
        let labels: Vec<u8> = px
            .iter()
            .enumerate()
            .map(|(i, p)| if i % 10 == 3 { NO_LABEL } else { p.0 })
            .collect();
        let mut out = vec![Cost::ZERO; px.len()];
        label_costs(&labels, &table, &mut out).unwrap();
        for (i, (&l, o)) in labels.iter().zip(&out).enumerate() {
            if l == NO_LABEL {
                prop_assert_eq!(*o, Cost::UNKNOWN, "pixel {}", i);
            } else {
                let want = appearance_cost_f64(values[l as usize] as f64 / COST_ONE, 1.0);
                prop_assert!((o.0 as f64 - want * COST_ONE).abs() <= 0.5);
            }
        }
        Ok(())
    });
}

#[test]
fn fused_appearance_cost_is_within_one_lsb_of_the_real_weighted_sum() {
    let px = prop::collection::vec((0u8..4, q15(), 0u8..4, q15()), 1..100);
    run("c_A", 1000, (px, 0u16..=32768), |(px, w_s)| {
        let (sem, rough) = (ReductionTable::SEMANTIC, ReductionTable::ROUGHNESS);
        let w = Weights::new(w_s, 32768 - w_s).unwrap();
        let n = px.len();
        let (mut cs, mut cr, mut ca) = (
            vec![Cost::ZERO; n],
            vec![Cost::ZERO; n],
            vec![Cost::ZERO; n],
        );
        let sc: Vec<u8> = px.iter().map(|p| p.0).collect();
        let sf: Vec<u16> = px.iter().map(|p| p.1).collect();
        let rc: Vec<u8> = px.iter().map(|p| p.2).collect();
        let rf: Vec<u16> = px.iter().map(|p| p.3).collect();
        appearance_costs(&sc, &sf, &sem, &mut cs).unwrap();
        appearance_costs(&rc, &rf, &rough, &mut cr).unwrap();
        fuse_maps(&cs, &cr, &w, UnknownPolicy::Strict, &mut ca).unwrap();
        for i in 0..n {
            let s = appearance_cost_f64(
                sem.values()[sc[i] as usize] as f64 / COST_ONE,
                sf[i] as f64 / COST_ONE,
            );
            let r = appearance_cost_f64(
                rough.values()[rc[i] as usize] as f64 / COST_ONE,
                rf[i] as f64 / COST_ONE,
            );
            let want = w_s as f64 * s + (32768 - w_s) as f64 * r;
            prop_assert!(
                (ca[i].0 as f64 - want).abs() <= 1.0,
                "got {}, want {want}",
                ca[i].0
            );
        }
        Ok(())
    });
}
