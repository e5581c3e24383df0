//! `leg_dh node` arguments (`RosArgs::parse`, `node_id`, `resolve`) on an argv of
//! arbitrary strings (split at NUL bytes), then start-up as `node::run` does it without
//! DDS: the `-p` overrides loaded, every topic resolved and checked with ros2-client's
//! `Name::parse`, the node name with `NodeName::new`, the core built.
#![no_main]

use leg_dh::node::args::RosArgs;
use leg_dh::node::core::Core;
use leg_dh::params;
use libfuzzer_sys::fuzz_target;
use ros2_client::{Name, NodeName};

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    let argv: Vec<&str> = text.split('\0').collect();
    let Ok(args) = RosArgs::parse(&argv) else {
        return;
    };
    let Ok(id) = args.node_id() else {
        return;
    };
    let _ = NodeName::new(&id.namespace, &id.name);
    for (from, to) in &args.remaps {
        for t in [from, to] {
            let r = args.resolve(&id, t);
            assert!(r.starts_with('/'), "'{t}' resolved to relative '{r}'");
            let _ = Name::parse(&r);
        }
    }
    let Ok((_, settings)) = params::load(&[], &args.params, &id) else {
        return;
    };
    let t = &settings.node.topics;
    let c = &settings.config.tracking;
    for n in [
        &t.desired_joint_angles,
        &t.desired_joint_states,
        &c.pelvis_topic,
        &c.femur_topic,
        &c.tibia_topic,
        &t.foot_target,
        &t.model_error,
        &t.joint_states,
        &t.robot_description,
        &t.diagnostics,
        &t.tf,
        &t.tf_static,
        &t.knee_calibration,
    ] {
        let r = args.resolve(&id, n);
        assert!(r.starts_with('/'), "'{n}' resolved to relative '{r}'");
        let _ = Name::parse(&r);
    }
    Core::new(settings, &id.name).expect("accepted parameters: node core");
});
