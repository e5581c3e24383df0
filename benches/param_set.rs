//! One parameter set, judged and applied as the node does it: a `SetParametersAtomically`
//! request of one value through the parameter gate, the accepted settings swapped into the
//! node core, and the outputs that depend on the model (the URDF text, /tf_static)
//! refreshed. Two kinds: a patient value (the leg and everything built from it change)
//! and a node limit (the model stays). Each iteration alternates between two values, so
//! every set is a real change. Figures in BENCHMARKS.md.
//!
//! Run: `cargo bench --bench param_set`

use std::hint::black_box;

use criterion::{criterion_group, criterion_main, Criterion};
use leg_dh::node::core::Core;
use leg_dh::node::param_gate::{to_raw, ParamGate};
use leg_dh::params::{self, Settings, Value};

fn param_set(c: &mut Criterion) {
    let mut g = c.benchmark_group("param_set");
    for (name, values) in [
        ("patient.femur_length", [0.453, 0.454]),
        ("max_foot_step", [0.01, 0.011]),
    ] {
        g.bench_function(name, |b| {
            let mut gate = ParamGate::new(params::defaults());
            let mut core = Core::new(Settings::defaults(), "leg_dh").expect("defaults");
            let mut k = 0usize;
            b.iter(|| {
                k += 1;
                let request = vec![to_raw(name, &Value::Double(values[k % 2]))];
                let (result, applied) = gate.set_atomically(request);
                assert!(result.successful, "{}", result.reason);
                let applied = applied.expect("a change");
                core.apply(applied);
                black_box((core.urdf().to_owned(), core.static_tf()))
            })
        });
    }
    g.finish();
}

criterion_group!(benches, param_set);
criterion_main!(benches);
