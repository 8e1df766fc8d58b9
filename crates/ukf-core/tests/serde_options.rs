//! `FilterOptions` serialized: a set written before `factor` existed
//! (without the field) reads back with the library default, and a set with
//! it round-trips.
#![cfg(feature = "serde")]

use ukf_core::{CholeskyPolicy, FactorOrder, FilterOptions, SigmaRedraw};

#[test]
fn options_without_the_factor_order_get_the_default() {
    let mut v = serde_json::to_value(FilterOptions {
        redraw: SigmaRedraw::Reuse,
        cholesky: CholeskyPolicy::JITTER,
        factor: FactorOrder::Sequential,
        ..FilterOptions::default()
    })
    .expect("serializes");
    assert_eq!(v["factor"], "sequential");
    v.as_object_mut().expect("an object").remove("factor");
    let back: FilterOptions = serde_json::from_value(v).expect("reads without `factor`");
    assert_eq!(back.factor, FactorOrder::Pipelined);
    assert_eq!(back.factor, FilterOptions::default().factor);
    assert_eq!(back.redraw, SigmaRedraw::Reuse);
    assert_eq!(back.cholesky, CholeskyPolicy::JITTER);
}

#[test]
fn options_with_the_factor_order_round_trip() {
    let o = FilterOptions {
        factor: FactorOrder::Sequential,
        ..FilterOptions::default()
    };
    let text = serde_json::to_string(&o).expect("serializes");
    let back: FilterOptions = serde_json::from_str(&text).expect("reads back");
    assert_eq!(back, o);
}
