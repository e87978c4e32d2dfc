<?xml version="1.0"?>
<!--
  CRANE planar biped, built from Table 2 of "Deep Deterministic Policy Gradient with Constraints for
  Gait Optimisation of Biped Robots".

  Table 2 (mass [kg], length [m], inertia [kg m^2]):
    torso 5.580 0.257 0.043320 | thigh 0.548 0.401 0.000680 | shank 0.813 0.300 0.000034
  Total mass 5.580 + 2 (0.548 + 0.813) = 8.302 kg.

  Assumptions (the paper does not state them):
  * Each link's centre of mass is at mid-length on the link axis.
  * The tabulated inertia is the in-plane (about y) inertia about the link's COM, taken as given even
    though it is far below a uniform rod's m l^2 / 12 (0.0307 / 0.0073 / 0.0061). ixx and izz are set to
    the same value; they play no role in sagittal motion.
  * The root link "torso" has its origin at the hip: the torso extends along +z from there, both legs
    hang along -z from the same hip point.
  * Feet are points: the fixed frames left_foot / right_foot at the shank ends.

  Conventions (see README, "Conventions and joint limits"): x forward, z up, every joint rotates about
  +y. A positive hip angle swings the thigh backwards relative to the torso; the knee angle is 0 for a
  straight leg and positive in flexion (no hyperextension).
  Joint limits in this convention:  hip [-100 deg, +30 deg], knee [0 deg, 100 deg] (the paper's q4 safety
  range "0-100 deg"). Effort 50 N m and velocity 15 rad/s are assumed (the paper gives none).
-->
<robot name="crane">
  <link name="torso">
    <inertial>
      <origin xyz="0 0 0.1285" rpy="0 0 0"/>
      <mass value="5.580"/>
      <inertia ixx="0.043320" ixy="0" ixz="0" iyy="0.043320" iyz="0" izz="0.043320"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.1285" rpy="0 0 0"/>
      <geometry><box size="0.06 0.12 0.257"/></geometry>
    </visual>
  </link>

  <!-- left leg -->
  <joint name="left_hip" type="revolute">
    <parent link="torso"/>
    <child link="left_thigh"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-1.7453292519943295" upper="0.5235987755982988" effort="50" velocity="15"/>
  </joint>
  <link name="left_thigh">
    <inertial>
      <origin xyz="0 0 -0.2005" rpy="0 0 0"/>
      <mass value="0.548"/>
      <inertia ixx="0.000680" ixy="0" ixz="0" iyy="0.000680" iyz="0" izz="0.000680"/>
    </inertial>
    <visual>
      <origin xyz="0 0 -0.2005" rpy="0 0 0"/>
      <geometry><cylinder radius="0.02" length="0.401"/></geometry>
    </visual>
  </link>
  <joint name="left_knee" type="revolute">
    <parent link="left_thigh"/>
    <child link="left_shank"/>
    <origin xyz="0 0 -0.401" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="0.0" upper="1.7453292519943295" effort="50" velocity="15"/>
  </joint>
  <link name="left_shank">
    <inertial>
      <origin xyz="0 0 -0.150" rpy="0 0 0"/>
      <mass value="0.813"/>
      <inertia ixx="0.000034" ixy="0" ixz="0" iyy="0.000034" iyz="0" izz="0.000034"/>
    </inertial>
    <visual>
      <origin xyz="0 0 -0.150" rpy="0 0 0"/>
      <geometry><cylinder radius="0.015" length="0.300"/></geometry>
    </visual>
  </link>
  <joint name="left_foot_joint" type="fixed">
    <parent link="left_shank"/>
    <child link="left_foot"/>
    <origin xyz="0 0 -0.300" rpy="0 0 0"/>
  </joint>
  <link name="left_foot"/>

  <!-- right leg (identical) -->
  <joint name="right_hip" type="revolute">
    <parent link="torso"/>
    <child link="right_thigh"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-1.7453292519943295" upper="0.5235987755982988" effort="50" velocity="15"/>
  </joint>
  <link name="right_thigh">
    <inertial>
      <origin xyz="0 0 -0.2005" rpy="0 0 0"/>
      <mass value="0.548"/>
      <inertia ixx="0.000680" ixy="0" ixz="0" iyy="0.000680" iyz="0" izz="0.000680"/>
    </inertial>
    <visual>
      <origin xyz="0 0 -0.2005" rpy="0 0 0"/>
      <geometry><cylinder radius="0.02" length="0.401"/></geometry>
    </visual>
  </link>
  <joint name="right_knee" type="revolute">
    <parent link="right_thigh"/>
    <child link="right_shank"/>
    <origin xyz="0 0 -0.401" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="0.0" upper="1.7453292519943295" effort="50" velocity="15"/>
  </joint>
  <link name="right_shank">
    <inertial>
      <origin xyz="0 0 -0.150" rpy="0 0 0"/>
      <mass value="0.813"/>
      <inertia ixx="0.000034" ixy="0" ixz="0" iyy="0.000034" iyz="0" izz="0.000034"/>
    </inertial>
    <visual>
      <origin xyz="0 0 -0.150" rpy="0 0 0"/>
      <geometry><cylinder radius="0.015" length="0.300"/></geometry>
    </visual>
  </link>
  <joint name="right_foot_joint" type="fixed">
    <parent link="right_shank"/>
    <child link="right_foot"/>
    <origin xyz="0 0 -0.300" rpy="0 0 0"/>
  </joint>
  <link name="right_foot"/>
</robot>
