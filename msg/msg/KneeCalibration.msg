# The patient's own knee and hip center as the node is learning them from tracking
# (coupling.learn). Published at most once a second, reliable and transient local, so a
# late subscriber gets the latest. Apply it with the ~/apply_calibration service.

# stamp: when the estimate was made; frame_id: empty (knots are joint values).
std_msgs/Header header

uint64 samples                       # tracking samples learned from since learning (re)started

# The knee translations as curves of knee flexion, on one knot grid (shape-preserving
# cubics, flat outside the knots), as coupling.* parameters take them.
float64[] flexion_knots              # rad
float64[] sliding_knots              # m, anterior tibial translation
float64[] medial_knots               # m, medial tibial translation
float64[] gap_knots                  # m, distraction
uint64[] knot_samples                # samples nearest each knot, since the knee curves started
                                     # under the current hip center
bool[] prior_only                    # true where the data weigh less than the prior there: the knot mostly keeps the configured curve
float64 flexion_covered_min          # rad
float64 flexion_covered_max          # rad
float64 sliding_rms                  # m, RMS residual of the fitted sliding
float64 medial_rms                   # m
float64 gap_rms                      # m

# The hip center by SCoRE, in the pelvis body's frame (calibration.pelvis.hip_center): the one
# the knee curves are learned under and applying would set, within 0.5 mm of the latest estimate.
bool hip_center_valid                # false while the hip motion cannot determine it
geometry_msgs/Point hip_center       # m
float64 hip_rms_residual             # m
float64 hip_range_of_motion          # rad

# Samples the knee curves refused as outliers since they (re)started: a translation outside
# the coupling.*_knots ranges, or, where the data determine the curves, more than 8 noise levels
# (hypot(uncertainty.k_c, uncertainty.k_xz)) from the last estimate.
uint64 outliers

# True when ~/apply_calibration would be accepted: enough motion, every value within its
# parameter's range, and each curve's residual RMS within 3 noise levels.
bool applicable

# Empty when applicable; else why not.
string status
