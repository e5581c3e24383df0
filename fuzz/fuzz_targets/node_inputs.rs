//! Everything the node takes from DDS, in any order: the five subscriptions
//! (`LegJointAngles`, `JointState`, three `PoseStamped`), the six rcl_interfaces parameter
//! services and `~/apply_calibration`, each payload decoded the way ros2-client does it,
//! then handled as the handlers of `src/node/io.rs` handle it (Core, ParamGate, the outputs encoded as
//! they would be sent).
//!
//! Input: `[setup u8]` then frames `[kind u8][dt_ms u8][len u16 LE][payload]` (see
//! `leg_dh_fuzz::frames`). `kind % 16` picks the input, `kind >= 128` makes the target's
//! send fail; `dt_ms` advances the clock. Invariants: a refused parameter request changes
//! nothing; an accepted one reconfigures the core; every decoded message re-encodes to
//! bytes that decode to the same encoding; every output encodes.
#![no_main]

use std::time::{Duration, Instant};

use leg_dh::measure::Body;
use leg_dh::msgs::{from_cdr, to_cdr, JointState, LegJointAngles, PoseStamped, RosMessage};
use leg_dh::node::core::Core;
use leg_dh::node::messages::TriggerRequest;
use leg_dh::node::param_gate::{to_ros, Accepted, ParamGate};
use leg_dh::params::{self, NodeId, Params};
use leg_dh_fuzz::{frames, service_request, subscription_sample};
use libfuzzer_sys::fuzz_target;
use ros2_client::parameters::raw;
use ros2_client::rcl_interfaces as rcl;

/// Decoded messages are re-encoded by the bag writer and the node: the encoding of a
/// decoded message must decode to itself (compared as bytes: NaN != NaN).
fn roundtrip<M: RosMessage>(m: &M) {
    let bytes = to_cdr(m).expect("a decoded message encodes");
    let back: M = from_cdr(&bytes).expect("our own encoding decodes");
    assert_eq!(to_cdr(&back).expect("re-encodes"), bytes, "CDR round trip");
}

fn sent<M: serde::Serialize>(m: &M) {
    to_cdr(m).expect("an output message encodes");
}

fn setup(flags: u8) -> Option<(Params, Core)> {
    let mut overrides = vec![];
    let mut put = |k: &str, v: &str| overrides.push((k.to_owned(), v.to_owned()));
    if flags & 1 != 0 {
        put("coupling.learn", "true");
    }
    if flags & 2 != 0 {
        put("foot_target_frame", "world");
    }
    if flags & 4 != 0 {
        put("publish_tf", "false");
    }
    if flags & 8 != 0 {
        put("apply_coupling_to_commands", "false");
    }
    let (params, settings) = params::load(&[], &overrides, &NodeId::default()).ok()?;
    let core = Core::new(settings, "leg_dh").expect("default settings make a core");
    Some((params, core))
}

fn apply(core: &mut Core, applied: Accepted) {
    for (_, v) in &applied.changed {
        let _ = to_ros(v);
    }
    core.apply(applied);
    sent(&core.urdf());
    if let Some(tf) = core.static_tf() {
        sent(&tf);
    }
}

/// `set` and `set_atomically` with the invariant that a refusal changes nothing.
fn judged(gate: &mut ParamGate, core: &mut Core, request: Vec<raw::Parameter>, atomic: bool) {
    let before = gate.current().clone();
    let n = request.len();
    let (all_refused, applied) = if atomic {
        let (r, a) = gate.set_atomically(request);
        (!r.successful, a)
    } else {
        let (rs, a) = gate.set(request);
        assert_eq!(rs.len(), n, "one result per parameter");
        (rs.iter().all(|r| !r.successful), a)
    };
    if all_refused {
        assert_eq!(
            gate.current(),
            &before,
            "a refused request changed parameters"
        );
        assert!(applied.is_none(), "a refused request applied settings");
    }
    if let Some(a) = applied {
        apply(core, a);
    }
}

fn pose(core: &mut Core, body: Body, msg: &PoseStamped, now: Instant) {
    let out = core.on_pose(body, msg, now);
    if let Some(tf) = &out.pelvis_tf {
        sent(tf);
    }
    for (error, joints, tf) in out.samples {
        sent(&error);
        sent(&joints);
        if let Some(tf) = tf {
            sent(&tf);
        }
    }
}

fuzz_target!(|data: &[u8]| {
    let Some((&flags, rest)) = data.split_first() else {
        return;
    };
    let Some((params, mut core)) = setup(flags) else {
        return;
    };
    let mut gate = ParamGate::new(params);
    let mut now = Instant::now();
    for f in frames(rest) {
        now += Duration::from_millis(f.dt_ms as u64);
        let send_ok = f.kind < 128;
        match f.kind % 16 {
            0 => {
                if let Some(m) = subscription_sample::<LegJointAngles>(f.body) {
                    roundtrip(&m);
                    if let Ok(t) = core.on_angles(&m, now) {
                        sent(&t);
                        core.target_sent(send_ok);
                    }
                }
            }
            1 => {
                if let Some(m) = subscription_sample::<JointState>(f.body) {
                    roundtrip(&m);
                    if let Ok(t) = core.on_joint_state(&m, now) {
                        sent(&t);
                        core.target_sent(send_ok);
                    }
                }
            }
            k @ 2..=4 => {
                if let Some(m) = subscription_sample::<PoseStamped>(f.body) {
                    roundtrip(&m);
                    let body = [Body::Pelvis, Body::Femur, Body::Tibia][k as usize - 2];
                    pose(&mut core, body, &m, now);
                }
            }
            5 => {
                if let Some(r) = service_request::<rcl::GetParametersRequest>(f.body) {
                    assert_eq!(gate.get(&r.names).len(), r.names.len());
                }
            }
            6 => {
                if let Some(r) = service_request::<rcl::GetParameterTypesRequest>(f.body) {
                    assert_eq!(gate.types(&r.names).len(), r.names.len());
                }
            }
            7 => {
                if let Some(r) = service_request::<rcl::SetParametersRequest>(f.body) {
                    judged(&mut gate, &mut core, r.parameter, false);
                }
            }
            8 => {
                if let Some(r) = service_request::<rcl::SetParametersRequest>(f.body) {
                    judged(&mut gate, &mut core, r.parameter, true);
                }
            }
            9 => {
                if let Some(r) = service_request::<rcl::ListParametersRequest>(f.body) {
                    let listed = gate.list(&r.prefixes, r.depth);
                    assert!(listed.names.iter().all(|n| gate.current().contains_key(n)));
                }
            }
            10 => {
                if let Some(r) = service_request::<rcl::DescribeParametersRequest>(f.body) {
                    assert_eq!(gate.describe(&r.names).len(), r.names.len());
                }
            }
            11 => {
                if service_request::<TriggerRequest>(f.body).is_some() {
                    if let Ok(request) = core.calibration_request() {
                        let raw = request
                            .iter()
                            .map(|(name, v)| raw::Parameter {
                                name: name.clone(),
                                value: to_ros(v).into(),
                            })
                            .collect();
                        judged(&mut gate, &mut core, raw, true);
                    }
                }
            }
            12 => {
                core.tick(now);
                let _ = core.next_tick(now);
            }
            13 => sent(&core.diagnostics(now)),
            14 => {
                if let Some(k) = core.learn_tick() {
                    sent(&k);
                }
            }
            _ => core.target_sent(send_ok),
        }
    }
});
