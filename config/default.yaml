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
