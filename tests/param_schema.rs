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
        // A knee bent 180° backwards, a tibia dislocated by 5 cm.
        ("joint_limits.knee_flexion.lower", -std::f64::consts::PI),
        ("joint_limits.knee_sliding.upper", 0.05),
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
            Err(e) => prop_assert!(e.to_string().starts_with(&format!("{}: ", spec.name)), "{}", e),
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

/// A knee-flexion command, stamped as a controller on our clock stamps one it sends at
/// `at` (the node judges a stamp against its arrival).
fn knee_command(theta: f64, at: Instant) -> leg_dh::msgs::LegJointAngles {
    static EPOCH: std::sync::OnceLock<Instant> = std::sync::OnceLock::new();
    let epoch = *EPOCH.get_or_init(|| at.checked_sub(Duration::from_secs(1000)).unwrap_or(at));
    let ns = 1_000_000_000 + at.saturating_duration_since(epoch).as_nanos() as i64;
    let header = leg_dh::msgs::Header {
        stamp: leg_dh::msgs::Time::from_nanos(ns),
        frame_id: String::new(),
    };
    let mut a = leg_dh::model::Anatomical::STRAIGHT;
    a.set(leg_dh::model::Joint::KneeFlexion, theta);
    leg_dh::msgs::LegJointAngles::from_anatomical(header, &a, String::new())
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
        let now = Instant::now();
        let t = core.on_angles(&knee_command(theta, now), now);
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

// --- every numeric parameter, every hostile value, through the node's own gate and core ---

use leg_dh::model::table::RIGHT;
use leg_dh::model::Joint;
use leg_dh::node::core::Core;
use leg_dh::node::param_gate::{from_ros, to_ros, ParamGate};
use nalgebra::{Quaternion, UnitQuaternion};
use ros2_client::parameters::raw;
use ros2_client::ParameterValue as Pv;
use std::time::{Duration, Instant};

/// The numbers that break naive code.
const HOSTILE: [f64; 7] = [
    0.0,
    -1.0,
    1e-300,
    1e300,
    f64::NAN,
    f64::INFINITY,
    f64::NEG_INFINITY,
];

/// What a client can send for `spec`: each hostile number (for an array, the whole array
/// and each element in turn), the range's ends, and every other wire type.
fn hostile_sets(spec: &params::Spec, default: &Value) -> Vec<Pv> {
    let Some((min, max)) = spec.kind.range() else {
        return vec![];
    };
    let text = || Pv::String("0.01".into());
    let others = |v: &mut Vec<Pv>| {
        v.extend([
            text(),
            Pv::Boolean(true),
            Pv::StringArray(vec!["0.01".into(), "0.02".into()]),
            Pv::IntegerArray(vec![0, 1]),
            Pv::BooleanArray(vec![true, false]),
            Pv::ByteArray(vec![1, 2]),
            Pv::NotSet,
        ])
    };
    let mut v = Vec::new();
    match default {
        Value::Double(d) => {
            v.extend(HOSTILE.iter().map(|x| Pv::Double(*x)));
            v.extend([Pv::Double(min), Pv::Double(max)]);
            // An integer of a value in range (rcl refuses it for a double parameter too),
            // and the array of the wrong kind.
            v.push(Pv::Integer(d.round() as i64));
            v.push(Pv::DoubleArray(vec![*d, *d]));
            others(&mut v);
        }
        Value::Doubles(xs) => {
            for x in HOSTILE {
                v.push(Pv::DoubleArray(vec![x; xs.len()]));
                for i in 0..xs.len() {
                    let mut e = xs.clone();
                    e[i] = x;
                    v.push(Pv::DoubleArray(e));
                }
            }
            v.extend([
                Pv::DoubleArray(vec![min; xs.len()]),
                Pv::DoubleArray(vec![max; xs.len()]),
                Pv::DoubleArray(vec![]),
                Pv::Double(xs[0]),
                Pv::Integer(xs[0].round() as i64),
                Pv::IntegerArray(xs.iter().map(|x| x.round() as i64).collect()),
            ]);
            others(&mut v);
        }
        _ => unreachable!("{}: a range on a non-numeric parameter", spec.name),
    }
    v
}

fn param(name: &str, value: Pv) -> raw::Parameter {
    raw::Parameter {
        name: name.to_owned(),
        value: value.into(),
    }
}

/// A target the core published, as the test knows it by hand, and the ones before it with
/// the instant each stopped being held.
#[derive(Clone)]
struct Published {
    foot: [f64; 3],
    theta: f64,
    orientation: UnitQuaternion<f64>,
    earlier: Vec<([f64; 3], f64, Instant)>,
}

/// Knee flexion θ alone puts the foot at (−L10·sin θ, 0, −(L4 + L10·cos θ)) in the URDF
/// root (the default `foot_target_frame`), turned by θ about the knee axis.
fn hand_foot(s: &params::Settings, theta: f64) -> [f64; 3] {
    let (l4, l10) = (s.config.femur_length, s.config.tibia_length);
    [-l10 * theta.sin(), 0.0, -(l4 + l10 * theta.cos())]
}

fn dist(a: [f64; 3], b: [f64; 3]) -> f64 {
    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
}

/// The rule that must refuse knee flexion θ at `at` after `last`, by hand, in the order
/// the rules are documented (joint limit, step and rotation from the held target, then
/// every earlier target held until T s ago within motion_window: step + speed · T, and
/// likewise for the turn); `None` when the command must get a target. With nothing
/// published the limits start from the straight leg, and no speed is judged.
fn hand_verdict(
    s: &params::Settings,
    last: Option<&Published>,
    theta: f64,
    at: Instant,
) -> Option<&'static str> {
    if !s.config.limits.get(Joint::KneeFlexion).contains(theta) {
        return Some("knee_flexion");
    }
    let (from, from_theta) = match last {
        Some(p) => (p.foot, p.theta),
        None => (hand_foot(s, 0.0), 0.0),
    };
    let l = &s.node.limits;
    let d = dist(hand_foot(s, theta), from);
    let angle = (theta - from_theta).abs();
    if d > l.max_foot_step {
        return Some("max_foot_step");
    }
    if angle > l.max_foot_rotation_step {
        return Some("max_foot_rotation_step");
    }
    for &(foot, th, until) in last.map_or(&[][..], |p| &p.earlier[..]) {
        let age = at.duration_since(until).as_secs_f64();
        if age >= l.motion_window {
            continue;
        }
        if dist(hand_foot(s, theta), foot) > l.max_foot_step + l.max_foot_speed * age {
            return Some("max_foot_speed");
        }
        if (theta - th).abs() > l.max_foot_rotation_step + l.max_foot_angular_speed * age {
            return Some("max_foot_angular_speed");
        }
    }
    None
}

/// One knee-flexion command to the live core, a second after the last; asserts the hand
/// verdict and, for a target, the hand position and the turn from the last target.
/// Returns whether a target went out.
fn drive(core: &mut Core, last: &mut Option<Published>, clock: &mut Instant, why: &str) -> bool {
    *clock += Duration::from_secs(1);
    // Alternate between two nearby flexions: 1.9 mm and 0.005 rad apart.
    let theta = match last {
        Some(p) if p.theta < 0.0125 => 0.015,
        _ => 0.01,
    };
    let s = core.settings().clone();
    let want = hand_verdict(&s, last.as_ref(), theta, *clock);
    let got = core.on_angles(&knee_command(theta, *clock), *clock);
    match (want, got) {
        (None, Ok(t)) => {
            let p = t.pose.position;
            let foot = hand_foot(&s, theta);
            assert!(
                dist([p.x, p.y, p.z], foot) < 1e-12,
                "{why}: target {p:?}, by hand {foot:?}"
            );
            let o = t.pose.orientation;
            let q = UnitQuaternion::from_quaternion(Quaternion::new(o.w, o.x, o.y, o.z));
            if let Some(prev) = last {
                let turn = prev.orientation.angle_to(&q);
                assert!(
                    (turn - (theta - prev.theta).abs()).abs() < 1e-9,
                    "{why}: turned {turn} rad from the last target, by hand {}",
                    (theta - prev.theta).abs()
                );
            }
            core.target_sent(true);
            let earlier = match last.take() {
                Some(mut p) => {
                    p.earlier.push((p.foot, p.theta, *clock));
                    p.earlier
                }
                None => Vec::new(),
            };
            *last = Some(Published {
                foot,
                theta,
                orientation: q,
                earlier,
            });
            true
        }
        (Some(rule), Err(e)) => {
            assert_eq!(e.field(), rule, "{why}: refused by {e}, by hand by {rule}");
            false
        }
        (want, got) => panic!("{why}: by hand {want:?}, the core gave {got:?}"),
    }
}

/// For every numeric parameter (from the schema, so a new one is covered) and every value
/// of [`hostile_sets`], through the node's parameter gate: a set is refused with a reason
/// that starts with the parameter's name and changes nothing, or it is accepted inside
/// the declared range and of the declared type. Each accepted set is applied to a live
/// core that has already published targets (the node's reconfigure path), and the
/// next command's outcome is the hand formula's: the hand target, or a refusal by the
/// rule the hand says (a model change that jumps the foot is held). The parameter is
/// then set back, and a command gets its hand target again.
#[test]
fn every_numeric_parameter_refuses_hostile_values_and_a_live_core_still_answers() {
    let mut gate = ParamGate::new(params::defaults());
    let mut core = Core::new(params::Settings::defaults(), "leg_dh").unwrap();
    let mut clock = Instant::now();
    let mut last = None;
    assert!(drive(&mut core, &mut last, &mut clock, "first command"));
    let (mut refused, mut accepted, mut held) = (0, 0, 0);
    for (spec, default) in schema() {
        for v in hostile_sets(spec, default) {
            let why = format!("{} = {v:?}", spec.name);
            let before = gate.current().clone();
            let (r, applied) = gate.set(vec![param(&spec.name, v.clone())]);
            if !r[0].successful {
                refused += 1;
                assert!(
                    r[0].reason.starts_with(&format!("{}: ", spec.name)),
                    "{why}: the reason does not name the parameter: {}",
                    r[0].reason
                );
                assert!(applied.is_none() && gate.current() == &before, "{why}");
                continue;
            }
            accepted += 1;
            let value = from_ros(v).unwrap();
            assert_eq!(value.ty(), spec.kind.ty(), "{why}");
            assert!(spec.check(&value).is_ok(), "{why}");
            let (min, max) = spec.kind.range().unwrap();
            let xs = match &value {
                Value::Double(x) => vec![*x],
                Value::Doubles(xs) => xs.clone(),
                other => panic!("{why}: accepted as {other:?}"),
            };
            assert!(
                xs.iter().all(|x| min <= *x && *x <= max),
                "{why}: accepted outside [{min}, {max}]"
            );
            assert_eq!(gate.current()[&spec.name], value, "{why}");
            if let Some(a) = applied {
                core.apply(a);
            }
            if !drive(&mut core, &mut last, &mut clock, &why) {
                held += 1;
            }
            let (r, applied) = gate.set(vec![param(&spec.name, to_ros(default))]);
            assert!(
                r[0].successful,
                "{why}: back to the default: {}",
                r[0].reason
            );
            if let Some(a) = applied {
                core.apply(a);
            }
            assert!(
                drive(
                    &mut core,
                    &mut last,
                    &mut clock,
                    &format!("{why}, then the default")
                ),
                "{why}: no target after the default came back"
            );
        }
    }
    assert_eq!(gate.current(), &params::defaults());
    // The test saw both outcomes, and accepted sets that held targets (a femur of 0.2 m
    // jumps the foot 253 mm; a step limit of 0.1 mm refuses a 1.9 mm step).
    assert!(
        refused > 300 && accepted > 30 && held > 5,
        "{refused} {accepted} {held}"
    );
}

// --- `-p` overrides ---

fn hostile_text() -> impl Strategy<Value = String> {
    let fixed: Vec<String> = [
        "0",
        "-1",
        "1e-300",
        "1e300",
        "nan",
        "NaN",
        ".nan",
        "inf",
        "-inf",
        ".inf",
        "-.inf",
        "1e400",
        "-1e400",
        "",
        " ",
        "[1,2]",
        "[1, 2, 3]",
        "[0, 0, 1e300]",
        "[.nan, 0, 0]",
        "[0.0, 0.0, 0.0, 1.0]",
        "[]",
        "true",
        "false",
        "'x'",
        "\"x\"",
        "x",
        "~",
        "null",
        "{a: 1}",
        "0.01",
        "1",
        "-",
        "'",
        "[",
        "{",
        "#",
        "a: b",
        "!!str 0.01",
        "&a 1",
        "*a",
        "right",
        "left",
        "leg/foot_target",
        "/x",
        "knee_flexion",
        "[knee_flexion]",
        "[knee_flexion, knee_flexion]",
        "0x10",
        "1_000",
        "+.5",
        "1e-7",
    ]
    .iter()
    .map(|s| s.to_string())
    .collect();
    prop_oneof![
        prop::sample::select(fixed),
        ".{0,24}",
        // Very long texts: a name is not a payload, a number is not a kilobyte.
        (1usize..5000, "[a-z0-9/_.\\[\\], ]").prop_map(|(n, c)| c.repeat(n)),
        (1usize..400).prop_map(|n| format!("[{}]", vec!["0.0"; n].join(", "))),
    ]
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(1500))]

    /// `--ros-args -p NAME:=TEXT` for any declared parameter and a hostile text: never a
    /// panic; anything accepted is of the declared type and passes its check, and the
    /// settings are those of the map. A string parameter takes its text as written when it
    /// is not a YAML string (`-p frame_prefix:=`), and that text is checked as any string
    /// value is, so it cannot carry a value past the rules.
    #[test]
    fn any_override_text_is_typed_and_checked_by_the_schema(i in 0usize..1000, text in hostile_text()) {
        let table = schema();
        let (spec, _) = &table[i % table.len()];
        let got = params::load(&[], &[(spec.name.clone(), text.clone())], &NodeId::default());
        match got {
            Ok((map, settings)) => {
                let v = &map[&spec.name];
                prop_assert_eq!(v.ty(), spec.kind.ty());
                prop_assert!(spec.check(v).is_ok(), "{} = {:?} accepted from {:?}", spec.name, v, text);
                prop_assert_eq!(&spec.get(&settings), v);
                if let Value::String(s) = v {
                    // As YAML reads it, or the text as written: nothing else.
                    let yaml = serde_yaml_ng::from_str::<serde_yaml_ng::Value>(&text).ok();
                    let as_yaml = yaml.as_ref().and_then(|y| y.as_str());
                    prop_assert!(as_yaml == Some(s.as_str()) || *s == text, "{:?} from {:?}", s, text);
                }
            }
            // A reason that names a parameter (this one, or the whole-map rule it broke).
            Err(e) => prop_assert!(e.key().is_some(), "{} from {:?}: {}", spec.name, text, e),
        }
    }
}

#[test]
fn a_string_parameter_takes_its_text_as_written_only_inside_its_rules() {
    let load = |name: &str, text: &str| {
        params::load(
            &[],
            &[(name.to_owned(), text.to_owned())],
            &NodeId::default(),
        )
    };
    // Not YAML strings: taken as written, then checked.
    let (m, _) = load("frame_prefix", "").unwrap();
    assert_eq!(m["frame_prefix"], Value::String(String::new()));
    let (m, _) = load("topics.foot_target", "true").unwrap();
    assert_eq!(m["topics.foot_target"], Value::String("true".into()));
    // The same fallback does not make a valid value of text its rules refuse.
    for (name, text) in [
        ("topics.foot_target", "[1,2]"),
        ("topics.foot_target", "1e300"),
        ("topics.foot_target", "{a: 1}"),
        ("foot_target_frame", ""),
        ("foot_target_frame", "'x y'"),
        ("patient.side", "[right]"),
        ("patient.side", "1"),
        ("procedure", "1e300"),
        ("frame_prefix", "/abs"),
    ] {
        let e = load(name, text).unwrap_err().to_string();
        assert!(e.starts_with(&format!("{name}: ")), "{name}:={text}: {e}");
    }
    // Numbers are never read from text that is not a number.
    for (name, text) in [
        ("max_foot_step", "'0.01'"),
        ("max_foot_step", "nan"),
        ("max_foot_step", "1e400"),
        ("max_foot_step", ""),
        ("calibration.pelvis.hip_center", "0"),
        ("calibration.pelvis.hip_center", "[0, 0]"),
    ] {
        let e = load(name, text).unwrap_err().to_string();
        assert!(e.starts_with(&format!("{name}: ")), "{name}:={text}: {e}");
    }
}

// --- joint-limit bounds ---

/// Each joint's limits may be set anywhere inside its bound from the leg table and
/// nowhere beyond it: past either end (and at a half turn) a set is refused, naming the
/// parameter and the bound.
#[test]
fn a_joint_limit_beyond_its_bound_is_refused_naming_the_parameter_and_the_bound() {
    let current = params::defaults();
    for joint in Joint::ALL {
        let b = RIGHT.rows[joint.index()].limit.bound;
        for end in ["lower", "upper"] {
            let name = format!("joint_limits.{}.{end}", joint.name());
            let spec = params::lookup(&name).unwrap();
            assert_eq!(spec.kind.range(), Some((b.lower, b.upper)), "{name}");
            let step = (b.upper - b.lower) * 1e-6;
            for x in [
                b.lower - step,
                b.upper + step,
                -std::f64::consts::PI,
                std::f64::consts::PI,
            ] {
                let e = judge_request(&current, &[(name.clone(), Value::Double(x))])
                    .unwrap_err()
                    .to_string();
                assert!(
                    e.starts_with(&format!("{name}: "))
                        && e.contains(&format!("[{}, {}]", b.lower, b.upper)),
                    "{name} = {x}: {e}"
                );
            }
            // The end of the bound on its own side is a limit one may set.
            let x = if end == "lower" { b.lower } else { b.upper };
            let (_, s) = judge_request(&current, &[(name.clone(), Value::Double(x))])
                .unwrap_or_else(|e| panic!("{name} = {x}: {e}"));
            let l = s.config.limits.get(joint);
            assert_eq!(if end == "lower" { l.lower } else { l.upper }, x);
        }
    }
    // No knee translation may be allowed a centimetre more than the paper's 21 mm.
    for j in [Joint::KneeSliding, Joint::KneeMedial, Joint::KneeGap] {
        let b = RIGHT.rows[j.index()].limit.bound;
        assert!(b.lower >= -0.031 && b.upper <= 0.031, "{j}");
    }
}

/// Each revolute bound is the smallest figure its norms give for the motion, plus 10°,
/// or 5° where only ligaments stop the joint (docs/model.md §10). The figures are the
/// sources' own, written out here: AAOS 1965, Boone & Azen 1979 (mean), Roaas &
/// Andersson 1982 (mean), Kapandji, Markolf et al. 1976.
#[test]
fn each_joint_bound_is_its_cited_norm_plus_the_margin() {
    let min = |v: &[f64]| v.iter().copied().fold(f64::INFINITY, f64::min);
    for (joint, lower, upper) in [
        // Extension: AAOS 30, Boone & Azen 12, Roaas & Andersson 9. Flexion: 120, 121, 120.
        (
            Joint::HipFlexion,
            -(min(&[30.0, 12.0, 9.0]) + 10.0),
            min(&[120.0, 121.0, 120.0]) + 10.0,
        ),
        // Abduction: 45, 41, 39. Adduction: 30, 27, 31.
        (
            Joint::HipAdduction,
            -(min(&[45.0, 41.0, 39.0]) + 10.0),
            min(&[30.0, 27.0, 31.0]) + 10.0,
        ),
        // External: 45, 44, 34. Internal: 45, 44, 33.
        (
            Joint::HipRotation,
            -(min(&[45.0, 44.0, 34.0]) + 10.0),
            min(&[45.0, 44.0, 33.0]) + 10.0,
        ),
        // Hyperextension: AAOS up to 10, Boone & Azen 1, ligament-limited. Flexion:
        // AAOS 135, Boone & Azen 141, Roaas & Andersson 143.
        (
            Joint::KneeFlexion,
            -(min(&[10.0, 1.0]) + 5.0),
            min(&[135.0, 141.0, 143.0]) + 10.0,
        ),
        // Laxity 2–4° near extension (Markolf et al.), ligament-limited.
        (Joint::KneeVarus, -(4.0 + 5.0), 4.0 + 5.0),
        // Kapandji at 90° of flexion: external 40°, internal 30°; ligament-limited.
        (Joint::KneeRotation, -(40.0 + 5.0), 30.0 + 5.0),
    ] {
        let b = RIGHT.rows[joint.index()].limit.bound;
        assert!(
            (b.lower - f64::to_radians(lower)).abs() < 1e-12
                && (b.upper - f64::to_radians(upper)).abs() < 1e-12,
            "{joint}: bound [{}°, {}°], the norms give [{lower}°, {upper}°]",
            b.lower.to_degrees(),
            b.upper.to_degrees()
        );
    }
    // Hand values of the rule's results, so a change to the figures above shows here too.
    let knee = RIGHT.rows[Joint::KneeFlexion.index()].limit.bound;
    assert!((knee.upper - 145f64.to_radians()).abs() < 1e-12);
    // Never past AAOS's 10° of hyperextension, where Beighton's hypermobility begins.
    assert!(knee.lower > -(10f64.to_radians()));
    let hip = RIGHT.rows[Joint::HipRotation.index()].limit.bound;
    assert!(
        hip.upper < (33.0f64 + 2.0 * 8.0).to_radians(),
        "within 2 SD of 33 ± 8°"
    );
}

// --- the README's interface table ---

/// Every topic a parameter names (`topics.*`, `tracking.*_topic`) is a row of the
/// README's interface table, with its default name and the message type the parameter's
/// description gives, and the table names no topic the schema lacks.
#[test]
fn the_readme_topic_table_is_the_schemas_topics() {
    let readme = std::fs::read_to_string(root().join("README.md")).unwrap();
    let start = readme
        .find("| topic | type | QoS |")
        .expect("README.md has no '| topic | type | QoS |' table");
    let rows: Vec<&str> = readme[start..]
        .lines()
        .skip(2)
        .take_while(|l| l.starts_with('|'))
        .collect();
    // (topic, type cell) of each `sub`/`pub` row; `a/{b,c}` is a/b and a/c.
    let mut table: Vec<(String, String)> = Vec::new();
    for row in &rows {
        let cells: Vec<&str> = row.split('|').map(str::trim).collect();
        let (what, ty) = (cells[1], cells[2]);
        let Some(name) = what
            .strip_prefix("sub `")
            .or_else(|| what.strip_prefix("pub `"))
            .and_then(|r| r.strip_suffix('`'))
        else {
            continue;
        };
        match name.split_once('{') {
            Some((head, rest)) => {
                let (alts, tail) = rest.split_once('}').unwrap();
                for a in alts.split(',') {
                    table.push((format!("{head}{a}{tail}"), ty.to_owned()));
                }
            }
            None => table.push((name.to_owned(), ty.to_owned())),
        }
    }
    let topics: Vec<(&params::Spec, &str)> = schema()
        .iter()
        .filter(|(s, _)| {
            s.name.starts_with("topics.")
                || (s.name.starts_with("tracking.") && s.name.ends_with("_topic"))
        })
        .map(|(s, v)| match v {
            Value::String(t) => (s, t.as_str()),
            other => panic!("{}: {other:?}", s.name),
        })
        .collect();
    assert!(topics.len() >= 13, "{}", topics.len());
    for (spec, default) in &topics {
        let rows: Vec<&(String, String)> = table.iter().filter(|(n, _)| n == default).collect();
        assert_eq!(
            rows.len(),
            1,
            "README topic table: {} ('{default}') has {} rows",
            spec.name,
            rows.len()
        );
        let ty = spec
            .description
            .split(['(', ',', ' ', ')'])
            .find(|w| w.contains("/msg/"))
            .unwrap_or_else(|| panic!("{}: the description names no message type", spec.name));
        assert!(
            rows[0].1.contains(&format!("`{ty}`")),
            "README topic table: `{default}` is {}, the schema says {ty}",
            rows[0].1
        );
    }
    for (name, _) in &table {
        assert!(
            topics.iter().any(|(_, d)| d == name),
            "README topic table names `{name}`, which no topic parameter has as its default"
        );
    }
}
