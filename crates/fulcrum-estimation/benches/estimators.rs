//! One EKF step, one Dong update (n = 10, 100, 1000), one refinement step, on the paper's circle.
use criterion::{BenchmarkId, Criterion, criterion_group, criterion_main};
use fulcrum_estimation::*;
use nalgebra::Point3;
use std::hint::black_box;

/// A pre-computed stream of the paper's circle (2 s per revolution, 1 kHz) so that the benches
/// time the estimator, not the trajectory.
fn stream(n: usize) -> Vec<Measurement> {
    let f = Point3::new(0.0, 0.0, 0.0);
    (0..n)
        .map(|k| {
            let t = k as f64 * 1e-3;
            let phase = std::f64::consts::PI * t;
            let p = Point3::new(0.075 * phase.cos(), 0.075 * phase.sin(), 0.25);
            Measurement::new(t, p, f - p).expect("valid")
        })
        .collect()
}

fn bench(c: &mut Criterion) {
    let samples = stream(20_000);
    let mut ekf = FulcrumEkf::new(EkfParams::default()).expect("valid");
    let mut k = 0;
    c.bench_function("ekf_step", |b| {
        b.iter(|| {
            // Wrap around by resetting so time stays monotonic.
            if k == samples.len() {
                k = 0;
                ekf.reset();
            }
            let out = ekf.update(black_box(&samples[k]));
            k += 1;
            out
        })
    });

    let mut group = c.benchmark_group("dong_update");
    for n in [10usize, 100, 1000] {
        let mut dong = DongLeastSquares::new(DongParams {
            buffer_len: n,
            ..DongParams::default()
        })
        .expect("valid");
        // Fill the buffer first: the steady state (add + evict) is what a controller pays.
        for m in &samples {
            dong.update(m);
        }
        let mut k = 0;
        let mut t0 = samples.last().map_or(0.0, |m| m.t());
        group.bench_with_input(BenchmarkId::from_parameter(n), &n, |b, _| {
            b.iter(|| {
                if k == samples.len() {
                    k = 0;
                    t0 += samples.len() as f64 * 1e-3;
                }
                let s = &samples[k];
                let m = Measurement::new(t0 + s.t(), *s.p_world(), s.dir_world().into_inner())
                    .expect("valid");
                k += 1;
                dong.update(black_box(&m))
            })
        });
    }
    group.finish();

    let mut refine = FulcrumRefinement::new(0.01).expect("valid");
    let f = Point3::new(0.001, 0.0, 0.0);
    let mut k = 0;
    c.bench_function("refinement_step", |b| {
        b.iter(|| {
            k = (k + 1) % samples.len();
            refine.update(black_box(&f), black_box(&samples[k]))
        })
    });
}

criterion_group!(benches, bench);
criterion_main!(benches);
