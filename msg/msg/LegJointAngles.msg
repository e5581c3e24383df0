# The anatomical joint values of the leg_dh model, one per canonical joint, in DH order.
# Anatomical values: radians or metres, 0 = the straight leg, positive in the named sense.
# (DH variables are q = q0 + S * anat; see the leg_dh README.)

# stamp: when the pose holds; frame_id: the model frame W (hip center) or empty.
std_msgs/Header header

float64 body_align      # m, superior shift of the whole leg (link 1)
float64 hip_flexion     # rad, hip flexion (link 2)
float64 hip_adduction   # rad, hip adduction (link 3)
float64 hip_rotation    # rad, hip internal rotation (link 4)
float64 knee_flexion    # rad, knee flexion (link 5)
float64 knee_sliding    # m, anterior tibial translation (link 6)
float64 knee_varus      # rad, knee varus (link 7)
float64 knee_medial     # m, medial tibial translation (link 8)
float64 knee_gap        # m, knee distraction (link 9)
float64 knee_rotation   # rad, tibial internal rotation (link 10)

# Procedure the values are for (its locked joints must be 0); empty = the configured one.
string procedure
