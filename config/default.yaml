# leg_dh parameters, in the ROS 2 parameter-file form, so the node loads this same file
# with --ros-args --params-file. SI units: metres and radians (REP 103).
# Any key may be left out of a user's file: it then takes the value given here.
leg_dh:
  ros__parameters:
    patient:
      side: right            # right | left
      femur_length: 0.453    # L4: hip centre -> femoral condyle centre, m (from CT)
      tibia_length: 0.372    # L10: tibia top -> ankle centre, m (from CT)
    # Anatomical values, 0 = straight leg, positive in the joint's named sense.
    # Defaults from SPEC.md's joint-range table; set per patient and procedure.
    joint_limits:
      body_align:
        lower: -0.05
        upper: 0.05   # m, superior shift of the whole leg (set-up offset)
      hip_flexion:
        lower: -0.3490658503988659
        upper: 2.0943951023931953   # -20 deg (extension) .. 120 deg; AAOS norms
      hip_adduction:
        lower: -0.7853981633974483
        upper: 0.5235987755982988   # -45 deg (abduction) .. 30 deg; AAOS norms
      hip_rotation:
        lower: -0.7853981633974483
        upper: 0.6981317007977318   # -45 deg (external) .. 40 deg (internal)
      knee_flexion:
        lower: -0.08726646259971647
        upper: 2.443460952792061   # -5 deg (hyperextension) .. 140 deg; 120 deg typical passive
      knee_sliding:
        lower: -0.021
        upper: 0.021   # m, anterior tibial translation; paper max 21 mm
      knee_varus:
        lower: -0.13962634015954636
        upper: 0.13962634015954636   # +-8 deg; ~0 below 10 deg flexion (anatomy, not a rule)
      knee_medial:
        lower: -0.002
        upper: 0.002   # m, medial tibial translation; magnitude assumed
      knee_gap:
        lower: 0.0
        upper: 0.003   # m, distraction; magnitude approximate
      knee_rotation:
        lower: -0.6108652381980153
        upper: 0.5235987755982988   # -35 deg (external) .. 30 deg (internal)
    # The procedure used when a command names none.
    procedure: full
    # Free joints per procedure; every other joint is locked at the straight leg.
    procedures:
      full: [body_align, hip_flexion, hip_adduction, hip_rotation, knee_flexion, knee_sliding, knee_varus, knee_medial, knee_gap, knee_rotation]
      # The paper's Discussion: knee arthroscopy uses links 1, 2, 3, 5, 7, 8 and 10.
      knee_arthroscopy: [body_align, hip_flexion, hip_adduction, knee_flexion, knee_varus, knee_medial, knee_rotation]
    # Rigid-body calibration from CT: each point in its own rigid body's frame (m).
    # These defaults put each body's frame on its segment at the straight leg.
    calibration:
      pelvis:
        hip_center: [0.0, 0.0, 0.0]
        model_frame_orientation: [0.0, 0.0, 0.0, 1.0]   # W's axes in the pelvis body's frame [qx, qy, qz, qw]
      femur:
        condyle_center: [0.0, 0.0, -0.453]
        ml_axis: [1.0, 0.0, 0.0]                        # points lateral
      tibia:
        tibia_top: [0.0, 0.0, 0.0]
        ankle_center: [0.0, 0.0, -0.372]
        ml_axis: [1.0, 0.0, 0.0]                        # points lateral
    # Uncertainty inputs (SPEC eqs 5-12); with the CT lengths above they give
    # tau1 = 1.59 mm, tau2 = 22.92 mm, e_max = 3.51 mm.
    uncertainty:
      phi: 0.003490658503988659        # 0.2 deg: angular error of the mechanical axes, rad
      k_c: 0.0003                     # CT point error, m
      k_xz: 0.00056                   # knee x-z translation error, m
      k_ts_max: 0.021                 # maximum tibial sliding, m
    # Knee sliding (anterior tibial translation) as a monotone cubic of knee flexion:
    # 0 mm at 0 deg, 14.5 mm at 86.6 deg, 21 mm at 120 deg; flat outside the knots.
    coupling:
      flexion_knots: [0.0, 1.5114551322270893, 2.0943951023931953]   # rad
      sliding_knots: [0.0, 0.0145, 0.021]                           # m
    # Tracked rigid bodies (geometry_msgs/msg/PoseStamped).
    tracking:
      pelvis_topic: /tracking/pelvis
      femur_topic: /tracking/femur
      tibia_topic: /tracking/tibia
      pairing_tolerance: 0.002        # s: stamps of one sample's three bodies may differ by this much
