//! The parameter schema drives everything: the shipped `config/default.yaml` and the
//! README's table are its output, every declared numeric parameter refuses values that
//! would switch a safety rule off, and no value of any type panics the loader or the
//! request judge (this file also runs in a debug build, with overflow checks on).

use leg_dh::params::{self, judge_request, schema, NodeId, Value};
use proptest::prelude::*;

fn root() -> std::path::PathBuf {
    std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

#[test]
fn config_default_yaml_is_the_schema_dump() {
    let want = params::params_file(
        &params::defaults(),
        params::NODE_NAME,
        params::DEFAULTS_HEADER,
    );
    let have = std::fs::read_to_string(root().join("config/default.yaml")).unwrap();
    assert!(
        have == want,
        "config/default.yaml is stale: run `leg_dh params > config/default.yaml`"
    );
}

#[test]
fn the_readme_table_is_the_schema_table() {
    let table = params::markdown_table(&params::defaults());
    let readme = std::fs::read_to_string(root().join("README.md")).unwrap();
    assert!(
        readme.contains(&table),
        "README.md's parameter table is stale: paste `leg_dh params --markdown`"
    );
}

#[test]
fn the_default_file_loads_to_the_defaults() {
    let text = std::fs::read_to_string(root().join("config/default.yaml")).unwrap();
    let (map, s) = params::load(&[text], &[], &NodeId::default()).unwrap();
    assert_eq!(map, params::defaults());
    assert_eq!(s, params::Settings::defaults());
    // Spot values by hand from the paper and the safety defaults.
    assert_eq!(s.config.femur_length, 0.453);
    assert_eq!(s.node.limits.max_foot_step, 0.02);
    assert_eq!(s.node.foot_target_frame, "pelvis");
    assert_eq!(s.node.topics.foot_target, "leg/foot_target");
}

#[test]
fn every_numeric_range_is_finite_and_excludes_disabling_values() {
    for (spec, default) in schema() {
        if let Some((min, max)) = spec.kind.range() {
            assert!(
                min.is_finite() && max.is_finite() && min <= max,
                "{}",
                spec.name
            );
            spec.check(default)
                .unwrap_or_else(|e| panic!("{}: default {e}", spec.name));
        }
        assert!(!spec.description.is_empty(), "{}", spec.name);
    }
    // Hand-chosen values that would switch a rule off or stall the node.
    for (name, v) in [
        ("max_foot_step", 1e300),
        ("max_foot_step", 0.0),
        ("diagnostics_period", 1e-12),
        ("diagnostics_period", 1e-6),
        ("tracking_timeout", 1e20),
        ("tracking_timeout", 1e-300),
        ("uncertainty.k_c", 1e300),
        ("max_foot_speed", 1e300),
        ("max_foot_angular_speed", 0.0),
        ("max_foot_rotation_step", 7.0),
    ] {
        let spec = params::lookup(name).unwrap();
        assert!(spec.check(&Value::Double(v)).is_err(), "{name} = {v}");
    }
}

#[test]
fn a_named_section_of_a_shared_file_is_read_for_a_namespaced_node() {
    let text = "/**:\n  ros__parameters:\n    max_foot_step: 0.01\n\
                left_leg:\n  ros__parameters:\n    patient: {side: left}\n    frame_prefix: left/\n\
                right_leg:\n  ros__parameters:\n    frame_prefix: right/\n";
    let left = NodeId {
        namespace: "/left_leg".into(),
        name: "left_leg".into(),
    };
    let (_, s) = params::load(&[text.to_owned()], &[], &left).unwrap();
    assert_eq!(s.config.side, leg_dh::model::Side::Left);
    assert_eq!(s.node.frame_prefix, "left/");
    assert_eq!(s.node.limits.max_foot_step, 0.01);
    // The fully qualified section wins over the bare name.
    let text2 = format!("{text}/left_leg/left_leg:\n  ros__parameters:\n    frame_prefix: l/\n");
    assert_eq!(
        params::load(&[text2], &[], &left)
            .unwrap()
            .1
            .node
            .frame_prefix,
        "l/"
    );
    let e = params::load(&[text.to_owned()], &[], &NodeId::default());
    assert!(e.is_ok(), "/** alone is a section for leg_dh");
}

fn any_value() -> impl Strategy<Value = Value> {
    let num = prop_oneof![
        Just(0.0),
        Just(-1.0),
        Just(1e-300),
        Just(1e300),
        Just(f64::NAN),
        Just(f64::INFINITY),
        Just(f64::NEG_INFINITY),
        Just(f64::MIN_POSITIVE),
        any::<f64>(),
        -1.0..1.0f64,
    ];
    prop_oneof![
        any::<bool>().prop_map(Value::Bool),
        num.clone().prop_map(Value::Double),
        ".{0,12}".prop_map(Value::String),
        prop::collection::vec(num, 0..6).prop_map(Value::Doubles),
        prop::collection::vec(".{0,8}", 0..4).prop_map(Value::Strings),
    ]
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(2000))]

    /// Any value of any type for any parameter: refused with a reason naming it, or
    /// accepted only inside its declared range, and the settings built from it agree.
    #[test]
    fn any_set_is_refused_or_inside_the_declared_range(i in 0usize..1000, v in any_value()) {
        let table = schema();
        let (spec, _) = &table[i % table.len()];
        let current = params::defaults();
        match judge_request(&current, &[(spec.name.clone(), v.clone())]) {
            Err(e) => prop_assert!(e.to_string().starts_with(spec.name.as_str()) || e.to_string().starts_with("joint_limits") || e.to_string().starts_with("coupling") || e.to_string().starts_with("patient") || e.to_string().starts_with("procedure") || e.to_string().starts_with("calibration"), "{}", e),
            Ok((map, settings)) => {
                prop_assert_eq!(v.ty(), spec.kind.ty());
                if let (Some((min, max)), Value::Double(x)) = (spec.kind.range(), &v) {
                    prop_assert!(*x >= min && *x <= max, "{} = {} accepted outside [{}, {}]", spec.name, x, min, max);
                }
                if let (Some((min, max)), Value::Doubles(xs)) = (spec.kind.range(), &v) {
                    prop_assert!(xs.iter().all(|x| *x >= min && *x <= max));
                }
                prop_assert_eq!(&map[&spec.name], &v);
                prop_assert_eq!(spec.get(&settings), v);
            }
        }
    }

    /// A params file with any YAML value for any key never panics and never yields a
    /// value outside its range.
    #[test]
    fn any_file_value_is_typed_by_the_schema(i in 0usize..1000, text in "[-+.0-9a-z\\[\\], ]{0,16}") {
        let table = schema();
        let (spec, _) = &table[i % table.len()];
        let parts: Vec<&str> = spec.name.split('.').collect();
        let mut body = String::new();
        for (depth, p) in parts.iter().enumerate() {
            body.push_str(&"  ".repeat(depth + 2));
            body.push_str(p);
            body.push(':');
            if depth + 1 == parts.len() {
                body.push(' ');
                body.push_str(&text);
            }
            body.push('\n');
        }
        let file = format!("leg_dh:\n  ros__parameters:\n{body}");
        if let Ok((map, _)) = params::load(&[file], &[], &NodeId::default()) {
            let v = &map[&spec.name];
            prop_assert!(spec.check(v).is_ok());
            prop_assert_eq!(v.ty(), spec.kind.ty());
        }
    }
}

fn knee_command(theta: f64) -> leg_dh::msgs::LegJointAngles {
    let mut a = leg_dh::model::Anatomical::STRAIGHT;
    a.set(leg_dh::model::Joint::KneeFlexion, theta);
    leg_dh::msgs::LegJointAngles::from_anatomical(Default::default(), &a, String::new())
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(500))]

    /// For every numeric parameter and the values that break naive code, a set is refused
    /// or in range, and afterwards the node's core still answers a valid command with the
    /// target a hand formula gives: knee flexion θ puts the foot at
    /// (−L10·sin θ, 0, −(L4 + L10·cos θ)) in the URDF root.
    #[test]
    fn after_any_set_a_valid_command_gets_the_hand_derived_target(
        i in 0usize..1000,
        v in prop_oneof![
            Just(Value::Double(0.0)), Just(Value::Double(-1.0)), Just(Value::Double(1e-300)),
            Just(Value::Double(1e300)), Just(Value::Double(f64::NAN)),
            Just(Value::Double(f64::INFINITY)), Just(Value::String("x".into())),
            Just(Value::Bool(true)), Just(Value::Doubles(vec![0.01, 0.02])),
        ],
    ) {
        let numeric: Vec<_> = schema().iter().filter(|(s, _)| matches!(s.kind, params::Kind::Double { .. })).collect();
        let (spec, _) = numeric[i % numeric.len()];
        let current = params::defaults();
        let settings = match judge_request(&current, &[(spec.name.clone(), v.clone())]) {
            Ok((_, s)) => s,
            Err(_) => params::Settings::defaults(),
        };
        let (l4, l10) = (settings.config.femur_length, settings.config.tibia_length);
        let mut core = leg_dh::node::core::Core::new(settings.clone(), "leg_dh").unwrap();
        let theta = 0.01;
        let knee = settings.config.limits.get(leg_dh::model::Joint::KneeFlexion);
        let t = core.on_angles(&knee_command(theta), std::time::Instant::now());
        if knee.contains(theta) && 2.0 * l10 * (theta / 2.0).sin() <= settings.node.limits.max_foot_step
            && theta <= settings.node.limits.max_foot_rotation_step {
            let t = t.unwrap();
            let p = t.pose.position;
            prop_assert!((p.x + l10 * theta.sin()).abs() < 1e-12, "{:?}", p);
            prop_assert!(p.y.abs() < 1e-12);
            prop_assert!((p.z + l4 + l10 * theta.cos()).abs() < 1e-12, "{:?}", p);
        } else {
            prop_assert!(t.is_err());
        }
    }
}
