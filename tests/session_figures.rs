//! The paper's validation on a synthetic session (shorter than the default 3.58 min, same
//! manoeuvres): the figures the README reports, checked against the simulator's ground
//! truth, which is built from plain rotations and shares no code with the model.

use leg_dh::params::LegConfig;
use leg_dh::sim::{simulate, SimOptions};

#[test]
fn synthetic_session_reproduces_the_papers_figures() {
    let dir = std::env::temp_dir().join(format!("leg_dh_figures_{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let bag = dir.join("session.mcap");
    let options = SimOptions {
        duration: 40.0,
        ..SimOptions::default()
    };
    let true_femur = options.femur_length;
    simulate(options, &bag).unwrap();
    let config = LegConfig::from_file(&dir.join("session.yaml")).unwrap();
    let out = leg_dh::cli::replay::run(&bag, &config, &dir.join("out"), false).unwrap();
    let s = &out.summary;
    let f = |v: &serde_json::Value| v.as_f64().unwrap();
    assert_eq!(out.samples, 4800);
    assert_eq!(f(&s["skipped"]["total_poses"]), 0.0);

    // Knee error (paper model): median about the CT length error, sub-millimetre.
    let ct_error = config.femur_length - true_femur;
    let knee_median = f(&s["errors"]["knee_error_norm"]["median"]);
    assert!(knee_median < 1e-3, "knee median {knee_median}");
    assert!(
        (knee_median - ct_error.abs()).abs() < 0.2e-3,
        "knee median {knee_median} vs CT error {ct_error}"
    );

    // Foot error of the paper's model follows the sliding, up to about 21 mm.
    let foot_max = f(&s["errors"]["foot_error_norm"]["max"]);
    assert!(
        (0.018..0.023).contains(&foot_max),
        "paper foot error max {foot_max}"
    );

    // With the true sliding put back, every sample is within e_max = 3.51 mm.
    let e_max = f(&s["uncertainty"]["e_max"]);
    assert!((e_max - 3.51e-3).abs() < 0.005e-3);
    let truth = &s["ground_truth"];
    assert_eq!(f(&truth["matched_samples"]), 4800.0);
    assert!(f(&truth["foot_error_with_true_sliding"]["max"]) < e_max);
    assert_eq!(f(&truth["with_true_sliding_within_e_max"]), 4800.0);

    // The coupled model's foot error stays under 2 mm at every sample.
    let coupled_max = f(&s["errors"]["foot_error_coupled_norm"]["max"]);
    assert!(coupled_max < 2e-3, "coupled foot error max {coupled_max}");
    assert_eq!(f(&s["within_bound"]), 4800.0);

    // The CSV has one row per sample plus the header, with the message-field columns.
    let csv = std::fs::read_to_string(dir.join("out/errors.csv")).unwrap();
    let mut lines = csv.lines();
    let header = lines.next().unwrap();
    for col in [
        "t",
        "knee_flexion",
        "knee_error_norm",
        "foot_error_coupled_norm",
        "uncertainty_bound",
        "within_bound",
    ] {
        assert!(header.split(',').any(|c| c == col), "missing column {col}");
    }
    assert_eq!(lines.count(), 4800);
    std::fs::remove_dir_all(&dir).ok();
}
