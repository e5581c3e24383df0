//! Run-time parameter sets, all-or-nothing per request.
//!
//! ros2-client calls the node's validator once per parameter of a request, then its set
//! action once per parameter, storing each value after its action succeeds
//! (`SetParametersAtomically`: validate all, then apply all; `SetParameters`: validate
//! and apply one by one). Validating each value alone against the current map would
//! refuse jointly valid changes (a joint range moved past its old upper bound: new lower
//! first) and, worse, let a jointly invalid batch be applied up to its first failing
//! member. So the validator only checks what a value can be judged on alone (known
//! name, same type, not start-up only) and remembers it; the first set action of the
//! request judges the whole request at once against the model, and either refuses it
//! before anything is stored or accepts it whole. The later set actions of that request
//! only confirm their part.
//!
//! The validator calls since the last set action are "the request". A request that
//! ros2-client aborts after some of its values passed here (a later name unknown to it)
//! leaves those behind; they are dropped when the next request starts (by age or a
//! repeated name). If one were still there, it could only add a refusal: every
//! accepted map is checked whole by [`params::build`], so the model is never invalid.

use std::time::{Duration, Instant};

use ros2_client::ParameterValue;

use super::params::{self, Params, Settings};

/// Validator calls older than this belong to an earlier request (one request's
/// validate and apply phases are one synchronous call in the spinner).
const REQUEST_WINDOW: Duration = Duration::from_secs(1);

#[derive(Debug)]
pub struct ParamGate {
    current: Params,
    /// Validated, not yet applied: (name, value, when).
    pending: Vec<(String, ParameterValue, Instant)>,
    /// Applied as part of the accepted request, waiting for their own set action.
    accepted: Vec<(String, ParameterValue)>,
}

impl ParamGate {
    pub fn new(declared: Params) -> Self {
        Self {
            current: declared,
            pending: Vec::new(),
            accepted: Vec::new(),
        }
    }

    pub fn current(&self) -> &Params {
        &self.current
    }

    /// What can be said of `name := value` alone.
    pub fn validate(&mut self, name: &str, value: &ParameterValue) -> Result<(), String> {
        let now = Instant::now();
        self.accepted.clear();
        self.pending
            .retain(|(n, _, at)| n != name && now.duration_since(*at) < REQUEST_WINDOW);
        let checked = self.check_alone(name, value);
        match checked {
            Ok(()) => self.pending.push((name.to_owned(), value.clone(), now)),
            Err(_) => self.pending.clear(), // the request is refused as a whole
        }
        checked
    }

    fn check_alone(&self, name: &str, value: &ParameterValue) -> Result<(), String> {
        let Some(old) = self.current.get(name) else {
            return Err(format!("{name}: no such parameter"));
        };
        if std::mem::discriminant(old) != std::mem::discriminant(value) {
            return Err(format!(
                "{name}: expected a value of type {:?}",
                old.to_parameter_type()
            ));
        }
        if old != value && params::is_startup_only(name) {
            return Err(format!(
                "{name}: topic names are read at start-up only (--params-file, -p or -r); restart the node to change it"
            ));
        }
        Ok(())
    }

    /// The set action: `Some(settings)` when the request changes the model (once per
    /// request, on its first set action), `None` when there is nothing new to apply.
    pub fn apply(
        &mut self,
        name: &str,
        value: &ParameterValue,
    ) -> Result<Option<Settings>, String> {
        if let Some(i) = self
            .accepted
            .iter()
            .position(|(n, v)| n == name && v == value)
        {
            self.accepted.remove(i);
            return Ok(None); // part of a request accepted whole
        }
        self.accepted.clear();
        let mut request: Vec<(String, ParameterValue)> =
            self.pending.drain(..).map(|(n, v, _)| (n, v)).collect();
        if !request.iter().any(|(n, v)| n == name && v == value) {
            // Not validated just before (a declaration at start-up): judged alone.
            self.check_alone(name, value)?;
            request = vec![(name.to_owned(), value.clone())];
        }
        let mut next = self.current.clone();
        for (n, v) in &request {
            next.insert(n.clone(), v.clone());
        }
        if next == self.current {
            return Ok(None); // the initial declaration, or a set to the same values
        }
        let settings = params::build(&next).map_err(|e| e.to_string())?;
        self.current = next;
        self.accepted = request
            .into_iter()
            .filter(|(n, v)| !(n == name && v == value))
            .collect();
        Ok(Some(settings))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn gate() -> ParamGate {
        let s = params::load(&[crate::config::DEFAULT_YAML.to_owned()], &[]).unwrap();
        ParamGate::new(params::declared(&s).unwrap())
    }

    fn d(v: f64) -> ParameterValue {
        ParameterValue::Double(v)
    }

    const LO: &str = "joint_limits.knee_flexion.lower";
    const HI: &str = "joint_limits.knee_flexion.upper";

    /// The default knee flexion range, read from the shipped file (not from the code).
    fn default_knee_range() -> (f64, f64) {
        let y: serde_yaml_ng::Value = serde_yaml_ng::from_str(crate::config::DEFAULT_YAML).unwrap();
        let k = &y["leg_dh"]["ros__parameters"]["joint_limits"]["knee_flexion"];
        (k["lower"].as_f64().unwrap(), k["upper"].as_f64().unwrap())
    }

    #[test]
    fn a_single_set_is_judged_against_the_model() {
        let mut g = gate();
        let (lo, _) = default_knee_range();
        g.validate(HI, &d(-1.0)).unwrap(); // a double: fine alone
        let e = g.apply(HI, &d(-1.0)).unwrap_err();
        assert!(e.contains("knee_flexion"), "{e}");
        assert_eq!(g.current()[HI], d(default_knee_range().1));
        g.validate(LO, &d(lo - 0.1)).unwrap();
        let s = g.apply(LO, &d(lo - 0.1)).unwrap().unwrap();
        let k = s.config.limits.get(crate::model::Joint::KneeFlexion);
        assert_eq!(k.lower, lo - 0.1);
        assert_eq!(g.current()[LO], d(lo - 0.1));
    }

    #[test]
    fn an_atomic_request_valid_only_as_a_whole_is_accepted_whole() {
        let mut g = gate();
        // A fourth coupling knot: either array alone has the wrong length.
        let flex = ParameterValue::DoubleArray(vec![0.0, 1.0, 1.5, 2.0]);
        let slide = ParameterValue::DoubleArray(vec![0.0, 0.01, 0.014, 0.02]);
        assert!(params::check_set(g.current(), "coupling.flexion_knots", &flex).is_err());
        assert!(params::check_set(g.current(), "coupling.sliding_knots", &slide).is_err());
        g.validate("coupling.flexion_knots", &flex).unwrap();
        g.validate("coupling.sliding_knots", &slide).unwrap();
        let s = g
            .apply("coupling.flexion_knots", &flex)
            .unwrap()
            .expect("the request changes the model");
        assert_eq!(s.config.coupling.flexion_knots, vec![0.0, 1.0, 1.5, 2.0]);
        assert_eq!(
            s.config.coupling.sliding_knots,
            vec![0.0, 0.01, 0.014, 0.02]
        );
        // The second set action of the same request only confirms its part.
        assert_eq!(g.apply("coupling.sliding_knots", &slide).unwrap(), None);
        assert_eq!(g.current()["coupling.sliding_knots"], slide);
    }

    #[test]
    fn an_atomic_request_with_a_bad_member_changes_nothing() {
        let mut g = gate();
        let before = g.current().clone();
        g.validate("max_foot_step", &d(0.01)).unwrap();
        g.validate(HI, &d(-1.0)).unwrap(); // a double: nothing to say alone
        let e = g.apply("max_foot_step", &d(0.01)).unwrap_err();
        assert!(e.contains("knee_flexion"), "{e}");
        assert_eq!(g.current(), &before);
        // ros2-client stops at the first failure; the next request starts clean.
        g.validate("max_foot_step", &d(0.01)).unwrap();
        let s = g.apply("max_foot_step", &d(0.01)).unwrap().unwrap();
        assert_eq!(s.node.max_foot_step, 0.01);
    }

    #[test]
    fn names_types_and_startup_only_keys_are_refused_alone() {
        let mut g = gate();
        assert!(g
            .validate("no.such", &d(1.0))
            .unwrap_err()
            .contains("no such"));
        let e = g
            .validate("max_foot_step", &ParameterValue::String("x".into()))
            .unwrap_err();
        assert!(e.contains("type"), "{e}");
        let topic = "topics.foot_target";
        let e = g
            .validate(topic, &ParameterValue::String("/elsewhere".into()))
            .unwrap_err();
        assert!(e.contains("start-up"), "{e}");
    }

    #[test]
    fn the_startup_declarations_change_nothing() {
        let mut g = gate();
        let declared = g.current().clone();
        for (n, v) in &declared {
            assert_eq!(g.apply(n, v).unwrap(), None, "{n}");
        }
        assert_eq!(g.current(), &declared);
    }
}
