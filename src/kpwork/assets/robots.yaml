# Robots the workbook renders. Paths starting with "pybullet_data/" are inside the pybullet_data
# package; others are relative to src/kpwork/assets/.
#   active_joints: the joints that move, in order (their angles are a dataset's `q`)
#   held: angles of the other joints (rad); sample_range: per active joint, the range (rad)
#   configurations are drawn from (inside the URDF limits, chosen to keep the arm in view and
#   off the floor); base_xyz / base_rpy: default pose of the robot base in the world frame.
panda:
  urdf: pybullet_data/franka_panda/panda.urdf
  # seed 000 moves the Panda in a vertical plane: joints 2, 4 and 6 have parallel axes (world y)
  # while joints 1, 3 and 5 are held at zero
  active_joints: [panda_joint2, panda_joint4, panda_joint6]
  held: {panda_joint1: 0.0, panda_joint3: 0.0, panda_joint5: 0.0, panda_joint7: 0.785,
         panda_finger_joint1: 0.02, panda_finger_joint2: 0.02}
  sample_range: [[-0.9, 0.9], [-2.9, -0.9], [0.5, 3.2]]
  base_xyz: [0.0, 0.0, 0.0]
  base_rpy: [0.0, 0.0, 0.0]
  render_overhead_px: 40000
excavator:
  urdf: excavator.urdf
  active_joints: [joint_1, joint_2, joint_3, joint_4]
  held: {}
  sample_range: [[-0.4, 0.4], [-0.17, 0.40], [0.24, 1.24], [0.30, 2.47]]
  # turned 0.45 rad towards the camera: swing then moves keypoints across the image, not only
  # along the line of sight, so all four joints are observed
  base_xyz: [-0.22, -0.62, 0.22]
  base_rpy: [0.0, 0.0, -0.45]
  render_overhead_px: 4500
