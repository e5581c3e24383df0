//! The parameter gate with structured requests: names from the schema, near-misses and
//! arbitrary text; every `ParameterValue` variant with arbitrary contents (NaN, inf,
//! huge arrays of strings) or a default nudged by a delta. Invariants: a refused request
//! changes nothing; the current map always makes valid settings; an accepted change
//! reports exactly what changed; every answer has one entry per name asked.
#![no_main]

use arbitrary::Arbitrary;
use leg_dh::node::param_gate::{from_ros, to_ros, ParamGate};
use leg_dh::params::{self, Settings, Value};
use libfuzzer_sys::fuzz_target;
use ros2_client::parameters::raw;
use ros2_client::ParameterValue;

#[derive(Arbitrary, Debug)]
enum Name {
    /// A name of the default map, by index.
    Known(u8),
    /// A known name with text appended (e.g. `procedures.full` + `x`).
    Suffixed(u8, String),
    /// A procedure of any name (procedures are the one open-ended namespace).
    Procedure(String),
    Any(String),
}

#[derive(Arbitrary, Debug)]
enum Val {
    NotSet,
    Bool(bool),
    Integer(i64),
    Double(f64),
    /// The current value of a known name, doubles moved by the delta.
    Nudged(u8, f64),
    String(String),
    Bytes(Vec<u8>),
    Bools(Vec<bool>),
    Integers(Vec<i64>),
    Doubles(Vec<f64>),
    Strings(Vec<String>),
    /// Joint names, as a procedure lists them (indices into the known joint names).
    Joints(Vec<u8>),
}

#[derive(Arbitrary, Debug)]
enum Op {
    Set(Vec<(Name, Val)>),
    Atomic(Vec<(Name, Val)>),
    Get(Vec<Name>),
    Types(Vec<Name>),
    Describe(Vec<Name>),
    List(Vec<String>, u64),
}

/// A joint name for a procedure's joint list: a canonical one, or one of two that are not.
fn joint(i: u8) -> String {
    let names = leg_dh::model::JOINT_NAMES;
    match i as usize % (names.len() + 2) {
        k if k < names.len() => names[k].to_owned(),
        k if k == names.len() => "ankle".to_owned(),
        _ => String::new(),
    }
}

fn name(gate: &ParamGate, n: &Name) -> String {
    let known = |i: u8| {
        let keys = gate.current().keys();
        let len = keys.len().max(1);
        gate.current()
            .keys()
            .nth(i as usize % len)
            .cloned()
            .unwrap_or_default()
    };
    match n {
        Name::Known(i) => known(*i),
        Name::Suffixed(i, s) => format!("{}{s}", known(*i)),
        Name::Procedure(s) => format!("procedures.{s}"),
        Name::Any(s) => s.clone(),
    }
}

fn value(gate: &ParamGate, v: &Val) -> ParameterValue {
    match v {
        Val::NotSet => ParameterValue::NotSet,
        Val::Bool(b) => ParameterValue::Boolean(*b),
        Val::Integer(i) => ParameterValue::Integer(*i),
        Val::Double(x) => ParameterValue::Double(*x),
        Val::Nudged(i, d) => {
            let len = gate.current().len().max(1);
            match gate.current().values().nth(*i as usize % len) {
                Some(Value::Double(x)) => ParameterValue::Double(x + d),
                Some(Value::Doubles(xs)) => {
                    ParameterValue::DoubleArray(xs.iter().map(|x| x + d).collect())
                }
                Some(other) => to_ros(other),
                None => ParameterValue::NotSet,
            }
        }
        Val::String(s) => ParameterValue::String(s.clone()),
        Val::Bytes(b) => ParameterValue::ByteArray(b.clone()),
        Val::Bools(b) => ParameterValue::BooleanArray(b.clone()),
        Val::Integers(i) => ParameterValue::IntegerArray(i.clone()),
        Val::Doubles(x) => ParameterValue::DoubleArray(x.clone()),
        Val::Strings(s) => ParameterValue::StringArray(s.clone()),
        Val::Joints(j) => ParameterValue::StringArray(j.iter().map(|i| joint(*i)).collect()),
    }
}

fn request(gate: &ParamGate, ps: &[(Name, Val)]) -> Vec<raw::Parameter> {
    ps.iter()
        .map(|(n, v)| raw::Parameter {
            name: name(gate, n),
            value: value(gate, v).into(),
        })
        .collect()
}

fn names(gate: &ParamGate, ns: &[Name]) -> Vec<String> {
    ns.iter().map(|n| name(gate, n)).collect()
}

fuzz_target!(|ops: Vec<Op>| {
    let mut gate = ParamGate::new(params::defaults());
    for op in &ops {
        let before = gate.current().clone();
        match op {
            Op::Set(ps) | Op::Atomic(ps) => {
                let req = request(&gate, ps);
                let n = req.len();
                let (refused, applied) = if matches!(op, Op::Set(_)) {
                    let (rs, a) = gate.set(req);
                    assert_eq!(rs.len(), n, "one result per parameter");
                    (rs.iter().all(|r| !r.successful), a)
                } else {
                    let (r, a) = gate.set_atomically(req);
                    (!r.successful, a)
                };
                if refused {
                    assert_eq!(gate.current(), &before, "a refused request changed the map");
                    assert!(applied.is_none(), "a refused request applied settings");
                }
                match applied {
                    Some(a) => {
                        let now = Settings::from_params(gate.current())
                            .expect("the gate accepted a map that makes no settings");
                        assert_eq!(a.settings, now, "applied settings are not the map's");
                        assert!(!a.changed.is_empty(), "a change that changed nothing");
                        for (k, v) in &a.changed {
                            assert_eq!(gate.current().get(k), Some(v), "{k} reported but not set");
                        }
                    }
                    None => assert_eq!(gate.current(), &before, "changed without applying"),
                }
            }
            Op::Get(ns) => {
                let ns = names(&gate, ns);
                let got = gate.get(&ns);
                let types = gate.types(&ns);
                assert_eq!(got.len(), ns.len());
                assert_eq!(types.len(), ns.len());
                for ((n, g), t) in ns.iter().zip(got).zip(types) {
                    assert_eq!(g.ptype, t, "{n}: get and get_types disagree");
                    if let Some(v) = gate.current().get(n) {
                        let back = from_ros(ParameterValue::from(g)).expect("our own value");
                        assert!(back == *v || format!("{back:?}") == format!("{v:?}"));
                    }
                }
            }
            Op::Types(ns) => {
                let ns = names(&gate, ns);
                assert_eq!(gate.types(&ns).len(), ns.len());
            }
            Op::Describe(ns) => {
                let ns = names(&gate, ns);
                let d = gate.describe(&ns);
                assert_eq!(d.len(), ns.len());
                for (n, d) in ns.iter().zip(&d) {
                    assert_eq!(&d.name, n);
                }
            }
            Op::List(prefixes, depth) => {
                let l = gate.list(prefixes, *depth);
                assert!(l.names.iter().all(|n| gate.current().contains_key(n)));
            }
        }
    }
});
