//! The safety filter's cost per control step (R29; target ≤ 2 µs): a
//! command it passes, one it must clamp (the bisection for `W*`), and the
//! repaired law's step beside them for scale.
//!
//! `cargo bench -p unified-control --bench safety`

use std::hint::black_box;

use avoidance_potential::Obstacle;
use criterion::{Criterion, criterion_group, criterion_main};
use unified_control::{
    Belief, ControllerConfig, Reference, SafetyFilter, SafetyMargins, UnifiedController,
};
use wmr_slip::{Actuator, Pose, SlipParams, WheelSpeeds};

fn bench(c: &mut Criterion) {
    let drive = Actuator {
        time_constant: 0.05,
        accel_limit: Some(40.0),
    };
    let f = SafetyFilter::new(drive, 0.02, 40.0, 0.125, SafetyMargins::default()).unwrap();
    let ob = [Obstacle::circle(8.0, 10.0, 2.0, 4.0).unwrap()];
    let slip = SlipParams {
        i_l: 0.1,
        i_r: 0.12,
        delta: 0.05,
    };
    let w = WheelSpeeds {
        left: 28.0,
        right: 30.0,
    };
    let sd = [0.01, 0.01];
    let slip_sd = [0.01, 0.01, 0.01];
    let far = Belief::new(0.0, 0.0, w, sd, &slip, slip_sd, 3.0);
    assert!(!f.filter(&far, &w, &ob).unwrap().active);
    // The first point on the way in where the command is clamped (the
    // bisection for W*), not replaced by braking.
    let near = (0..4000)
        .map(|i| {
            let s = 4.0 - 1e-3 * f64::from(i);
            Belief::new(8.0 - s, 10.0 - s, w, sd, &slip, slip_sd, 3.0)
        })
        .find(|b| {
            let out = f.filter(b, &w, &ob).unwrap();
            out.active && out.safe && out.wheels.left != 0.0
        })
        .expect("a clamped command");
    let mut g = c.benchmark_group("safety_filter");
    g.bench_function("passes", |b| {
        b.iter(|| f.filter(black_box(&far), black_box(&w), &ob).unwrap())
    });
    g.bench_function("clamps", |b| {
        b.iter(|| f.filter(black_box(&near), black_box(&w), &ob).unwrap())
    });
    let mut ctl = UnifiedController::new(ControllerConfig::default()).unwrap();
    let pose = Pose {
        x: 5.0,
        y: 5.5,
        theta: 0.8,
    };
    let r = Reference {
        x: 5.1,
        y: 5.4,
        xdot: 1.4,
        ydot: 1.4,
        ..Reference::default()
    };
    g.bench_function("law_step_for_scale", |b| {
        b.iter(|| ctl.step(black_box(&pose), &slip, &r, &ob).unwrap())
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
