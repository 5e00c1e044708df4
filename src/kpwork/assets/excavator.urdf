<?xml version="1.0"?>
<!-- A 1:10 scale excavator arm (Huina-1580-like), authored for kpwork from primitive shapes.

Joints 2-4 are seed 002 Appendix A's (Listing A.1, excavator_assembly.urdf) at a tenth of the
listing's size: the listing's CAD model is ten times the scale model (boom joint-to-joint 3.007
units, stick 1.709), so the boom is 0.301 m and the stick 0.171 m. Their origins (xyz divided by
ten, rpy as listed, 3.1416 and -1.5708 included), axes and limits are the listing's, so the
angles mean what the thesis's angles mean (tests/test_excavator_appendix.py writes the
listing's chain out and compares):
  joint_2 (boom)   xyz -0.1942 -0.020757 0.5673  rpy 0 0.076088 0          axis 0 1 0
  joint_3 (stick)  xyz -2.7107 0 1.3011          rpy 0 -0.98702 3.1416     axis 0 1 0
  joint_4 (bucket) xyz -0.027179 0 -1.7083       rpy -1.5708 -0.060798 3.1416  axis 0 0 1
In the listing's body frame the boom points along -x; at zero angles it rises 30.0 deg above
the horizontal (25.6 deg inside the boom frame plus joint_2's 0.076 rad pitch), the stick leaves
the boom's line 60 deg downwards, and a positive stick angle folds the stick further in (73.7
deg off the boom's line at 0.24 rad, 131 deg at 1.24 rad); a positive boom angle raises the
boom and a positive bucket angle curls the bucket towards the stick's outside.

Ours, where the listing is silent: joint_1 (swing; the listing lost it) turns about the base's
vertical, and its origin's yaw of pi puts the listing's body frame (boom along -x) on our base
frame (x forward, the arm's direction; y to the arm's left; z up); its limit, +-0.6 rad, keeps
the arm's side within about 35 deg of facing the camera. The shapes are boxes along each link
(the listing's meshes are not given); the bucket's plate runs along the bucket frame's x with
its walls towards its y, which puts its centre of mass 21 deg from x towards y, as the listing's
bucket inertial origin (0.37286 0.15186 0.02067, 22 deg). Collision shapes repeat the visuals
(for ray tests); inertia is nominal: the workbook renders and solves kinematics, it does not
simulate the arm's dynamics. -->
<robot name="excavator_1to10">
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

  <!-- ours: the listing lost the swing joint; yaw pi turns the listing's body frame (boom
       along -x) onto the base's forward x -->
  <joint name="joint_1" type="revolute">
    <parent link="base_link"/><child link="body_link"/>
    <origin xyz="0 0 0.055" rpy="0 0 3.141592653589793"/>
    <axis xyz="0 0 1"/>
    <limit lower="-0.6" upper="0.6" effort="10" velocity="0.4"/>
  </joint>
  <!-- body_link frame: x backwards, y to the arm's right (the listing's body frame) -->
  <link name="body_link">
    <inertial><mass value="1.0"/><inertia ixx="0.01" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial>
    <visual><origin xyz="0.03 0 0.04"/><geometry><box size="0.26 0.20 0.08"/></geometry><material name="body"/></visual>
    <collision><origin xyz="0.03 0 0.04"/><geometry><box size="0.26 0.20 0.08"/></geometry></collision>
    <visual><origin xyz="-0.03 -0.045 0.12"/><geometry><box size="0.10 0.09 0.08"/></geometry><material name="cab"/></visual>
    <collision><origin xyz="-0.03 -0.045 0.12"/><geometry><box size="0.10 0.09 0.08"/></geometry></collision>
    <visual><origin xyz="0.13 0 0.10"/><geometry><box size="0.06 0.19 0.06"/></geometry><material name="track"/></visual>
    <collision><origin xyz="0.13 0 0.10"/><geometry><box size="0.06 0.19 0.06"/></geometry></collision>
  </link>

  <!-- Appendix A joint_2, xyz / 10 -->
  <joint name="joint_2" type="revolute">
    <parent link="body_link"/><child link="arm_link"/>
    <origin xyz="-0.01942 -0.0020757 0.05673" rpy="0 0.076088 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-0.17" upper="0.4" effort="10" velocity="0.4"/>
  </joint>
  <!-- boom: a box along the boom's line, from joint_2 towards joint_3 at
       (-0.27107 0 0.13011), i.e. turned -2.69408 rad about y -->
  <link name="arm_link">
    <inertial><mass value="0.3"/><inertia ixx="0.001" iyy="0.001" izz="0.001" ixy="0" ixz="0" iyz="0"/></inertial>
    <visual><origin xyz="-0.135229 0 0.064908" rpy="0 -2.694083 0"/><geometry><box size="0.32 0.04 0.05"/></geometry><material name="boom"/></visual>
    <collision><origin xyz="-0.135229 0 0.064908" rpy="0 -2.694083 0"/><geometry><box size="0.32 0.04 0.05"/></geometry></collision>
  </link>

  <!-- Appendix A joint_3, xyz / 10 -->
  <joint name="joint_3" type="revolute">
    <parent link="arm_link"/><child link="wrist_link"/>
    <origin xyz="-0.27107 0 0.13011" rpy="0 -0.98702 3.1416"/>
    <axis xyz="0 1 0"/>
    <limit lower="0.24" upper="1.24" effort="10" velocity="0.4"/>
  </joint>
  <!-- stick: a box along the stick's line, from joint_3 towards joint_4 at
       (-0.0027179 0 -0.17083), i.e. turned 1.586705 rad about y -->
  <link name="wrist_link">
    <inertial><mass value="0.2"/><inertia ixx="0.001" iyy="0.001" izz="0.001" ixy="0" ixz="0" iyz="0"/></inertial>
    <visual><origin xyz="-0.0012726 0 -0.0799899" rpy="0 1.586705 0"/><geometry><box size="0.20 0.035 0.04"/></geometry><material name="stick"/></visual>
    <collision><origin xyz="-0.0012726 0 -0.0799899" rpy="0 1.586705 0"/><geometry><box size="0.20 0.035 0.04"/></geometry></collision>
  </link>

  <!-- Appendix A joint_4, xyz / 10 -->
  <joint name="joint_4" type="revolute">
    <parent link="wrist_link"/><child link="bucket_link"/>
    <origin xyz="-0.0027179 0 -0.17083" rpy="-1.5708 -0.060798 3.1416"/>
    <axis xyz="0 0 1"/>
    <limit lower="0.3" upper="2.47" effort="10" velocity="0.4"/>
  </joint>
  <!-- bucket: the frame's z is the joint axis (across the arm); the plate runs along x (each
       box turned -pi/2 about x so that its thickness lies along y), the walls rise towards y -->
  <link name="bucket_link">
    <inertial><mass value="0.1"/><inertia ixx="0.001" iyy="0.001" izz="0.001" ixy="0" ixz="0" iyz="0"/></inertial>
    <visual><origin xyz="0.045 0 0" rpy="-1.570796 0 0"/><geometry><box size="0.09 0.07 0.012"/></geometry><material name="bucket"/></visual>
    <collision><origin xyz="0.045 0 0" rpy="-1.570796 0 0"/><geometry><box size="0.09 0.07 0.012"/></geometry></collision>
    <visual><origin xyz="0.005 0.03 0" rpy="-1.570796 0 0"/><geometry><box size="0.012 0.07 0.06"/></geometry><material name="bucket"/></visual>
    <collision><origin xyz="0.005 0.03 0" rpy="-1.570796 0 0"/><geometry><box size="0.012 0.07 0.06"/></geometry></collision>
    <visual><origin xyz="0.045 0.025 0.032" rpy="-1.570796 0 0"/><geometry><box size="0.09 0.006 0.05"/></geometry><material name="bucket"/></visual>
    <collision><origin xyz="0.045 0.025 0.032" rpy="-1.570796 0 0"/><geometry><box size="0.09 0.006 0.05"/></geometry></collision>
    <visual><origin xyz="0.045 0.025 -0.032" rpy="-1.570796 0 0"/><geometry><box size="0.09 0.006 0.05"/></geometry><material name="bucket"/></visual>
    <collision><origin xyz="0.045 0.025 -0.032" rpy="-1.570796 0 0"/><geometry><box size="0.09 0.006 0.05"/></geometry></collision>
  </link>
  <joint name="bucket_tip" type="fixed">
    <parent link="bucket_link"/><child link="bucket_tip_link"/>
    <origin xyz="0.09 0 0"/>
  </joint>
  <link name="bucket_tip_link">
    <inertial><mass value="0.001"/><inertia ixx="1e-6" iyy="1e-6" izz="1e-6" ixy="0" ixz="0" iyz="0"/></inertial>
  </link>
</robot>
