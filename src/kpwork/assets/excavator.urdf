<?xml version="1.0"?>
<!-- A 1:14 scale excavator arm (Huina-1580-like), authored for kpwork from primitive shapes.

Joint structure after seed 002 Appendix A (excavator_assembly.urdf): body swing (joint_1,
vertical axis), boom (joint_2), stick (joint_3) and bucket (joint_4). The appendix's CAD model
is at ten times our size (boom joint-to-joint 3.0, stick 1.71 units); divided by ten that gives
a 0.30 m boom and a 0.171 m stick, a 1:14-like arm. Joint limits of joints 2-4 are the
appendix's; the swing limit is ours (the appendix listing lost it), kept to +-0.6 rad so the
arm's side stays within about 35 degrees of facing the camera.

Frames: x forward along the arm, y to the arm's left, z up. Boom, stick and bucket turn about
-y, so a positive angle turns the link counter-clockwise as seen from -y (the camera side):
the boom rises, the stick and bucket curl outwards. Zero angles: boom 25.6 deg above
horizontal (the appendix's home elevation, atan(1.3011 / 2.7107)), stick and bucket as set by
the fixed rotations in their joint origins. Collision shapes repeat the visuals (for ray tests); inertia is nominal: the
workbook renders and solves kinematics, it does not simulate the arm's dynamics. -->
<robot name="excavator_1to14">
  <material name="track"><color rgba="0.18 0.18 0.20 1"/></material>
  <material name="body"><color rgba="0.95 0.68 0.10 1"/></material>
  <material name="cab"><color rgba="0.30 0.55 0.80 1"/></material>
  <material name="boom"><color rgba="0.90 0.55 0.05 1"/></material>
  <material name="stick"><color rgba="0.80 0.25 0.15 1"/></material>
  <material name="bucket"><color rgba="0.30 0.32 0.36 1"/></material>

  <link name="base_link">
    <inertial><mass value="1.0"/><inertia ixx="0.01" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial>
    <visual><origin xyz="0 0.085 0.025"/><geometry><box size="0.34 0.06 0.05"/></geometry><material name="track"/></visual>
    <collision><origin xyz="0 0.085 0.025"/><geometry><box size="0.34 0.06 0.05"/></geometry></collision>
    <visual><origin xyz="0 -0.085 0.025"/><geometry><box size="0.34 0.06 0.05"/></geometry><material name="track"/></visual>
    <collision><origin xyz="0 -0.085 0.025"/><geometry><box size="0.34 0.06 0.05"/></geometry></collision>
    <visual><origin xyz="0 0 0.04"/><geometry><box size="0.22 0.12 0.03"/></geometry><material name="track"/></visual>
    <collision><origin xyz="0 0 0.04"/><geometry><box size="0.22 0.12 0.03"/></geometry></collision>
  </link>

  <joint name="joint_1" type="revolute">
    <parent link="base_link"/><child link="body_link"/>
    <origin xyz="0 0 0.055" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-0.6" upper="0.6" effort="10" velocity="0.4"/>
  </joint>
  <link name="body_link">
    <inertial><mass value="1.0"/><inertia ixx="0.01" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial>
    <visual><origin xyz="-0.03 0 0.04"/><geometry><box size="0.26 0.20 0.08"/></geometry><material name="body"/></visual>
    <collision><origin xyz="-0.03 0 0.04"/><geometry><box size="0.26 0.20 0.08"/></geometry></collision>
    <visual><origin xyz="0.03 0.045 0.12"/><geometry><box size="0.10 0.09 0.08"/></geometry><material name="cab"/></visual>
    <collision><origin xyz="0.03 0.045 0.12"/><geometry><box size="0.10 0.09 0.08"/></geometry></collision>
    <visual><origin xyz="-0.13 0 0.10"/><geometry><box size="0.06 0.19 0.06"/></geometry><material name="track"/></visual>
    <collision><origin xyz="-0.13 0 0.10"/><geometry><box size="0.06 0.19 0.06"/></geometry></collision>
  </link>

  <joint name="joint_2" type="revolute">
    <parent link="body_link"/><child link="arm_link"/>
    <origin xyz="0.08 -0.02 0.09" rpy="0 -0.447 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-0.17" upper="0.40" effort="10" velocity="0.4"/>
  </joint>
  <link name="arm_link">
    <inertial><mass value="0.3"/><inertia ixx="0.001" iyy="0.001" izz="0.001" ixy="0" ixz="0" iyz="0"/></inertial>
    <visual><origin xyz="0.15 0 0"/><geometry><box size="0.32 0.04 0.05"/></geometry><material name="boom"/></visual>
    <collision><origin xyz="0.15 0 0"/><geometry><box size="0.32 0.04 0.05"/></geometry></collision>
  </link>

  <joint name="joint_3" type="revolute">
    <parent link="arm_link"/><child link="wrist_link"/>
    <origin xyz="0.30 0 0" rpy="0 2.60 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="0.24" upper="1.24" effort="10" velocity="0.4"/>
  </joint>
  <link name="wrist_link">
    <inertial><mass value="0.2"/><inertia ixx="0.001" iyy="0.001" izz="0.001" ixy="0" ixz="0" iyz="0"/></inertial>
    <visual><origin xyz="0.08 0 0"/><geometry><box size="0.20 0.035 0.04"/></geometry><material name="stick"/></visual>
    <collision><origin xyz="0.08 0 0"/><geometry><box size="0.20 0.035 0.04"/></geometry></collision>
  </link>

  <joint name="joint_4" type="revolute">
    <parent link="wrist_link"/><child link="bucket_link"/>
    <origin xyz="0.171 0 0" rpy="0 1.20 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="0.30" upper="2.47" effort="10" velocity="0.4"/>
  </joint>
  <link name="bucket_link">
    <inertial><mass value="0.1"/><inertia ixx="0.001" iyy="0.001" izz="0.001" ixy="0" ixz="0" iyz="0"/></inertial>
    <visual><origin xyz="0.045 0 0.0"/><geometry><box size="0.09 0.07 0.012"/></geometry><material name="bucket"/></visual>
    <collision><origin xyz="0.045 0 0.0"/><geometry><box size="0.09 0.07 0.012"/></geometry></collision>
    <visual><origin xyz="0.005 0 0.03"/><geometry><box size="0.012 0.07 0.06"/></geometry><material name="bucket"/></visual>
    <collision><origin xyz="0.005 0 0.03"/><geometry><box size="0.012 0.07 0.06"/></geometry></collision>
    <visual><origin xyz="0.045 -0.032 0.025"/><geometry><box size="0.09 0.006 0.05"/></geometry><material name="bucket"/></visual>
    <collision><origin xyz="0.045 -0.032 0.025"/><geometry><box size="0.09 0.006 0.05"/></geometry></collision>
    <visual><origin xyz="0.045 0.032 0.025"/><geometry><box size="0.09 0.006 0.05"/></geometry><material name="bucket"/></visual>
    <collision><origin xyz="0.045 0.032 0.025"/><geometry><box size="0.09 0.006 0.05"/></geometry></collision>
  </link>
  <joint name="bucket_tip" type="fixed">
    <parent link="bucket_link"/><child link="bucket_tip_link"/>
    <origin xyz="0.09 0 0"/>
  </joint>
  <link name="bucket_tip_link">
    <inertial><mass value="0.001"/><inertia ixx="1e-6" iyy="1e-6" izz="1e-6" ixy="0" ixz="0" iyz="0"/></inertial>
  </link>
</robot>
