//! `LegConfig::from_yaml_str` (the CLI's `--config`) on arbitrary text. Invariants: a
//! config it accepts builds every model object (leg, knee coupling, measurer, URDF, the
//! node's core), its default procedure exists, `to_params_yaml` reads back to the same
//! config, and `fk` runs with it.
#![no_main]

use leg_dh::node::core::Core;
use leg_dh::params::LegConfig;
use leg_dh::params::Settings;
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    let Ok(config) = LegConfig::from_yaml_str(text) else {
        return;
    };
    config
        .knee_coupling()
        .expect("accepted config: knee coupling");
    config.measurer().expect("accepted config: measurer");
    config
        .procedure(None)
        .expect("accepted config: default procedure");
    let leg = config.leg().expect("accepted config: leg");
    leg_dh::urdf::LinkTree::new(&leg, &config.limits)
        .urdf()
        .expect("accepted config: urdf");
    let back = LegConfig::from_yaml_str(&config.to_params_yaml()).expect("own dump reads back");
    assert_eq!(
        back, config,
        "to_params_yaml does not read back to the same config"
    );
    let mut s = Settings::defaults();
    s.config = config.clone();
    Core::new(s, "leg_dh").expect("accepted config: node core");
    let lines = "0 0 0 0 0 0 0 0 0 0\n0,0.3,0.1,0,0.5,0,0,0,0,0\n";
    let mut out = Vec::new();
    leg_dh::cli::fk::run(&config, None, false, lines.as_bytes(), &mut out).expect("fk runs");
    leg_dh::cli::fk::run(&config, None, true, lines.as_bytes(), &mut out).expect("fk --dh runs");
});
