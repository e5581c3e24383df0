# How far the DH model, driven by the measured joint values, is from the tracked leg.
# All positions and vectors are in the tracking frame, in metres.

# stamp: the stamp of the tracking sample; frame_id: the tracking frame.
std_msgs/Header header

geometry_msgs/Point knee_measured      # m, knee (femoral condyle center) as tracked
geometry_msgs/Point knee_model         # m, knee as the model puts it
geometry_msgs/Point foot_measured      # m, foot (ankle center) as tracked
geometry_msgs/Point foot_model         # m, foot as the model puts it

geometry_msgs/Vector3 knee_error       # m, knee_model - knee_measured
geometry_msgs/Vector3 foot_error       # m, foot_model - foot_measured
# m, foot error of the coupled model (knee_sliding, knee_medial and knee_gap set from
# knee_flexion by the configured coupling curves, docs/model.md §9): coupled model foot - foot_measured
geometry_msgs/Vector3 foot_error_coupled

float64 knee_error_norm                # m, |knee_error|
float64 foot_error_norm                # m, |foot_error|
float64 foot_error_coupled_norm        # m, |foot_error_coupled|
float64 uncertainty_bound              # m, e_max: the model's foot uncertainty bound (docs/model.md §8)
# true if foot_error_coupled_norm <= uncertainty_bound: the bound is on the foot once the
# knee sliding is accounted for, which the paper model (translations zero) never is
bool within_bound

# The measured joint values the model was driven with; out-of-limit values are reported
# as measured, never dropped or clamped.
LegJointAngles measured_angles         # rad / m per joint, as in LegJointAngles
# Canonical names of the measured joints outside their configured limits; empty = none.
string[] out_of_limits                 # no unit; joint names
