<?xml version="1.0"?>
<!--
  jaco6: a Kinova JACO2-like 6-DOF arm (j2n6s300 kinematics) with a 3-finger KG-3-like hand.

  Written for vfh-tamp from the facts in docs/jaco.md (joint origins, limits, velocities,
  efforts, masses, bounding sizes of the official meshes). No third-party file was copied:
  every shape is a primitive, and each visual equals its collision shape.

  Conventions and choices (see robots/README.md):
  - every joint rotates about its own z axis; joint angles equal the physical JACO2 angles
    (Home = 4.8047 2.9248 1.002 4.2032 1.4458 1.3233 rad);
  - joints 1, 4, 5, 6 are continuous on the real arm and are revolute here with limits
    -2pi..+2pi so that planners see finite bounds;
  - link inertias are those of solid primitives with the published link masses;
  - finger joints: proximal 0..1.51 rad (facts), tip 0..1.51 rad (chosen); all revolute, no
    <mimic> (pybullet ignores it), so the caller drives all six;
  - finger geometry: the proximal segment leaves its knuckle splayed 1.134 rad (65 deg) from the
    hand axis at q = 0 and the distal segment is bent 0.49 rad (28 deg) further inwards; with
    these the inner gap between the middle knuckles follows the facts' opening table
    (0.115 m at q = 0, 0.078 m at 0.6, 0.062 m at 0.8);
  - load with URDF_USE_IMPLICIT_CYLINDER, otherwise pybullet turns cylinders into convex hulls.
-->
<robot name="jaco6">
  <material name="carbon"><color rgba="0.15 0.15 0.17 1.0"/></material>
  <material name="actuator"><color rgba="0.55 0.57 0.60 1.0"/></material>
  <material name="hand"><color rgba="0.25 0.25 0.28 1.0"/></material>
  <material name="finger"><color rgba="0.70 0.70 0.72 1.0"/></material>
  <material name="fingertip"><color rgba="0.85 0.55 0.20 1.0"/></material>

  <link name="base_link">
    <inertial>
      <origin xyz="0 0 0.0785" rpy="0 0 0"/>
      <mass value="0.468"/>
      <inertia ixx="0.001168" ixy="0" ixz="0" iyy="0.001168" iyz="0" izz="0.000413"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.0785" rpy="0 0 0"/>
      <geometry><cylinder radius="0.042" length="0.157"/></geometry>
      <material name="actuator"/>
    </visual>
    <collision>
      <origin xyz="0 0 0.0785" rpy="0 0 0"/>
      <geometry><cylinder radius="0.042" length="0.157"/></geometry>
    </collision>
  </link>

  <joint name="joint_1" type="revolute">
    <parent link="base_link"/>
    <child link="link_1"/>
    <origin xyz="0 0 0.15675" rpy="0 3.141593 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-6.283185" upper="6.283185" effort="40" velocity="0.628"/>
    <dynamics damping="0.0" friction="0.0"/>
  </joint>
  <!-- shoulder: link_1's z points down, so the body spans z in [-0.16, 0] -->
  <link name="link_1">
    <inertial>
      <origin xyz="0 0 -0.08" rpy="0 0 0"/>
      <mass value="0.748"/>
      <inertia ixx="0.001926" ixy="0" ixz="0" iyy="0.001926" iyz="0" izz="0.000660"/>
    </inertial>
    <visual>
      <origin xyz="0 0 -0.08" rpy="0 0 0"/>
      <geometry><cylinder radius="0.042" length="0.16"/></geometry>
      <material name="actuator"/>
    </visual>
    <collision>
      <origin xyz="0 0 -0.08" rpy="0 0 0"/>
      <geometry><cylinder radius="0.042" length="0.16"/></geometry>
    </collision>
  </link>

  <joint name="joint_2" type="revolute">
    <parent link="link_1"/>
    <child link="link_2"/>
    <origin xyz="0 0.0016 -0.11875" rpy="-1.570796 0 3.141593"/>
    <axis xyz="0 0 1"/>
    <limit lower="0.8203" upper="5.4629" effort="80" velocity="0.628"/>
    <dynamics damping="0.0" friction="0.0"/>
  </joint>
  <!-- upper arm: capsule along -y from the shoulder axis to the elbow axis (0.41 m) -->
  <link name="link_2">
    <inertial>
      <origin xyz="0 -0.205 0" rpy="1.570796 0 0"/>
      <mass value="0.99"/>
      <inertia ixx="0.020204" ixy="0" ixz="0" iyy="0.020204" iyz="0" izz="0.000792"/>
    </inertial>
    <visual>
      <origin xyz="0 -0.205 0" rpy="1.570796 0 0"/>
      <geometry><capsule radius="0.040" length="0.41"/></geometry>
      <material name="carbon"/>
    </visual>
    <collision>
      <origin xyz="0 -0.205 0" rpy="1.570796 0 0"/>
      <geometry><capsule radius="0.040" length="0.41"/></geometry>
    </collision>
  </link>

  <joint name="joint_3" type="revolute">
    <parent link="link_2"/>
    <child link="link_3"/>
    <origin xyz="0 -0.410 0" rpy="0 3.141593 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="0.3316" upper="5.9516" effort="40" velocity="0.628"/>
    <dynamics damping="0.0" friction="0.0"/>
  </joint>
  <!-- forearm: capsule along +y from the elbow axis to the wrist (0.207 m) -->
  <link name="link_3">
    <inertial>
      <origin xyz="0 0.1035 0" rpy="-1.570796 0 0"/>
      <mass value="0.676"/>
      <inertia ixx="0.004529" ixy="0" ixz="0" iyy="0.004529" iyz="0" izz="0.000414"/>
    </inertial>
    <visual>
      <origin xyz="0 0.1035 0" rpy="-1.570796 0 0"/>
      <geometry><capsule radius="0.035" length="0.207"/></geometry>
      <material name="carbon"/>
    </visual>
    <collision>
      <origin xyz="0 0.1035 0" rpy="-1.570796 0 0"/>
      <geometry><capsule radius="0.035" length="0.207"/></geometry>
    </collision>
  </link>

  <joint name="joint_4" type="revolute">
    <parent link="link_3"/>
    <child link="link_4"/>
    <origin xyz="0 0.2073 -0.0114" rpy="-1.570796 0 3.141593"/>
    <axis xyz="0 0 1"/>
    <limit lower="-6.283185" upper="6.283185" effort="20" velocity="0.838"/>
    <dynamics damping="0.0" friction="0.0"/>
  </joint>
  <!-- wrist 1: capsule along the 0.0741 m offset to joint 5, direction (0, -0.5, -0.866) -->
  <link name="link_4">
    <inertial>
      <origin xyz="0 -0.018515 -0.03207" rpy="2.617994 0 0"/>
      <mass value="0.426"/>
      <inertia ixx="0.000785" ixy="0" ixz="0" iyy="0.000785" iyz="0" izz="0.000218"/>
    </inertial>
    <visual>
      <origin xyz="0 -0.018515 -0.03207" rpy="2.617994 0 0"/>
      <geometry><capsule radius="0.032" length="0.0741"/></geometry>
      <material name="actuator"/>
    </visual>
    <collision>
      <origin xyz="0 -0.018515 -0.03207" rpy="2.617994 0 0"/>
      <geometry><capsule radius="0.032" length="0.0741"/></geometry>
    </collision>
  </link>

  <joint name="joint_5" type="revolute">
    <parent link="link_4"/>
    <child link="link_5"/>
    <origin xyz="0 -0.03703 -0.06414" rpy="1.047198 0 3.141593"/>
    <axis xyz="0 0 1"/>
    <limit lower="-6.283185" upper="6.283185" effort="20" velocity="0.838"/>
    <dynamics damping="0.0" friction="0.0"/>
  </joint>
  <!-- wrist 2: same offset, rolled 60 deg from wrist 1 (the non-spherical 60 deg wrist) -->
  <link name="link_5">
    <inertial>
      <origin xyz="0 -0.018515 -0.03207" rpy="2.617994 0 0"/>
      <mass value="0.426"/>
      <inertia ixx="0.000785" ixy="0" ixz="0" iyy="0.000785" iyz="0" izz="0.000218"/>
    </inertial>
    <visual>
      <origin xyz="0 -0.018515 -0.03207" rpy="2.617994 0 0"/>
      <geometry><capsule radius="0.032" length="0.0741"/></geometry>
      <material name="actuator"/>
    </visual>
    <collision>
      <origin xyz="0 -0.018515 -0.03207" rpy="2.617994 0 0"/>
      <geometry><capsule radius="0.032" length="0.0741"/></geometry>
    </collision>
  </link>

  <joint name="joint_6" type="revolute">
    <parent link="link_5"/>
    <child link="link_6"/>
    <origin xyz="0 -0.03703 -0.06414" rpy="1.047198 0 3.141593"/>
    <axis xyz="0 0 1"/>
    <limit lower="-6.283185" upper="6.283185" effort="20" velocity="0.838"/>
    <dynamics damping="0.0" friction="0.0"/>
  </joint>
  <!-- hand: a cylinder along -z from the joint 6 origin to the palm face at z = -0.121 -->
  <link name="link_6">
    <inertial>
      <origin xyz="0 0 -0.0605" rpy="0 0 0"/>
      <mass value="0.99"/>
      <inertia ixx="0.001778" ixy="0" ixz="0" iyy="0.001778" iyz="0" izz="0.001140"/>
    </inertial>
    <visual>
      <origin xyz="0 0 -0.0605" rpy="0 0 0"/>
      <geometry><cylinder radius="0.048" length="0.121"/></geometry>
      <material name="hand"/>
    </visual>
    <collision>
      <origin xyz="0 0 -0.0605" rpy="0 0 0"/>
      <geometry><cylinder radius="0.048" length="0.121"/></geometry>
    </collision>
  </link>

  <!-- end_effector: the DH tool point, 0.16 m down the hand axis; its +z points out of the palm -->
  <joint name="joint_end_effector" type="fixed">
    <parent link="link_6"/>
    <child link="end_effector"/>
    <origin xyz="0 0 -0.1600" rpy="3.141593 0 1.570796"/>
  </joint>
  <link name="end_effector">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.001"/>
      <inertia ixx="1e-8" ixy="0" ixz="0" iyy="1e-8" iyz="0" izz="1e-8"/>
    </inertial>
  </link>

  <!--
    grasp_frame: where a grasped cylinder's axis sits. Same orientation as end_effector
    (+z = hand axis out of the palm, +x = finger closing direction, +y = the held cylinder's
    axis). On the hand axis midway between finger 1 (y = +0.0313) and fingers 2, 3
    (y = -0.0271), and 0.050 m beyond the knuckles (z = -0.1147 - 0.050): a 7.5 cm cylinder's
    surface is then 6.5 mm clear of the palm face (z = -0.121) and meets the fingers near
    their middle knuckles.
  -->
  <joint name="joint_grasp_frame" type="fixed">
    <parent link="link_6"/>
    <child link="grasp_frame"/>
    <origin xyz="0 0.0021 -0.165" rpy="3.141593 0 1.570796"/>
  </joint>
  <link name="grasp_frame">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.001"/>
      <inertia ixx="1e-8" ixy="0" ixz="0" iyy="1e-8" iyz="0" izz="1e-8"/>
    </inertial>
  </link>

  <!-- finger 1 -->
  <joint name="finger_1_joint" type="revolute">
    <parent link="link_6"/>
    <child link="finger_1_proximal"/>
    <origin xyz="0.00279 0.03126 -0.11467" rpy="-1.570796 0.436796 1.570796"/>
    <axis xyz="0 0 1"/>
    <limit lower="0.0" upper="1.51" effort="2.0" velocity="1.0"/>
    <dynamics damping="0.01" friction="0.0"/>
  </joint>
  <link name="finger_1_proximal">
    <inertial>
      <origin xyz="0.022 0 0" rpy="0 0 0"/>
      <mass value="0.01"/>
      <inertia ixx="1.0e-6" ixy="0" ixz="0" iyy="3.4e-6" iyz="0" izz="3.2e-6"/>
    </inertial>
    <visual>
      <origin xyz="0.022 0 0" rpy="0 0 0"/>
      <geometry><box size="0.058 0.023 0.026"/></geometry>
      <material name="finger"/>
    </visual>
    <collision>
      <origin xyz="0.022 0 0" rpy="0 0 0"/>
      <geometry><box size="0.058 0.023 0.026"/></geometry>
    </collision>
  </link>
  <joint name="finger_1_tip_joint" type="revolute">
    <parent link="finger_1_proximal"/>
    <child link="finger_1_distal"/>
    <origin xyz="0.044 0 0" rpy="0 0 0.49"/>
    <axis xyz="0 0 1"/>
    <limit lower="0.0" upper="1.51" effort="2.0" velocity="1.0"/>
    <dynamics damping="0.01" friction="0.0"/>
  </joint>
  <link name="finger_1_distal">
    <inertial>
      <origin xyz="0.0225 0 0" rpy="0 0 0"/>
      <mass value="0.01"/>
      <inertia ixx="7.6e-7" ixy="0" ixz="0" iyy="2.7e-6" iyz="0" izz="2.8e-6"/>
    </inertial>
    <visual>
      <origin xyz="0.0225 0 0" rpy="0 0 0"/>
      <geometry><box size="0.053 0.0225 0.020"/></geometry>
      <material name="fingertip"/>
    </visual>
    <collision>
      <origin xyz="0.0225 0 0" rpy="0 0 0"/>
      <geometry><box size="0.053 0.0225 0.020"/></geometry>
    </collision>
  </link>
  <!-- finger 2 -->
  <joint name="finger_2_joint" type="revolute">
    <parent link="link_6"/>
    <child link="finger_2_proximal"/>
    <origin xyz="0.02226 -0.02707 -0.11482" rpy="-1.570796 0.436796 -1.570796"/>
    <axis xyz="0 0 1"/>
    <limit lower="0.0" upper="1.51" effort="2.0" velocity="1.0"/>
    <dynamics damping="0.01" friction="0.0"/>
  </joint>
  <link name="finger_2_proximal">
    <inertial>
      <origin xyz="0.022 0 0" rpy="0 0 0"/>
      <mass value="0.01"/>
      <inertia ixx="1.0e-6" ixy="0" ixz="0" iyy="3.4e-6" iyz="0" izz="3.2e-6"/>
    </inertial>
    <visual>
      <origin xyz="0.022 0 0" rpy="0 0 0"/>
      <geometry><box size="0.058 0.023 0.026"/></geometry>
      <material name="finger"/>
    </visual>
    <collision>
      <origin xyz="0.022 0 0" rpy="0 0 0"/>
      <geometry><box size="0.058 0.023 0.026"/></geometry>
    </collision>
  </link>
  <joint name="finger_2_tip_joint" type="revolute">
    <parent link="finger_2_proximal"/>
    <child link="finger_2_distal"/>
    <origin xyz="0.044 0 0" rpy="0 0 0.49"/>
    <axis xyz="0 0 1"/>
    <limit lower="0.0" upper="1.51" effort="2.0" velocity="1.0"/>
    <dynamics damping="0.01" friction="0.0"/>
  </joint>
  <link name="finger_2_distal">
    <inertial>
      <origin xyz="0.0225 0 0" rpy="0 0 0"/>
      <mass value="0.01"/>
      <inertia ixx="7.6e-7" ixy="0" ixz="0" iyy="2.7e-6" iyz="0" izz="2.8e-6"/>
    </inertial>
    <visual>
      <origin xyz="0.0225 0 0" rpy="0 0 0"/>
      <geometry><box size="0.053 0.0225 0.020"/></geometry>
      <material name="fingertip"/>
    </visual>
    <collision>
      <origin xyz="0.0225 0 0" rpy="0 0 0"/>
      <geometry><box size="0.053 0.0225 0.020"/></geometry>
    </collision>
  </link>
  <!-- finger 3 -->
  <joint name="finger_3_joint" type="revolute">
    <parent link="link_6"/>
    <child link="finger_3_proximal"/>
    <origin xyz="-0.02226 -0.02707 -0.11482" rpy="-1.570796 0.436796 -1.570796"/>
    <axis xyz="0 0 1"/>
    <limit lower="0.0" upper="1.51" effort="2.0" velocity="1.0"/>
    <dynamics damping="0.01" friction="0.0"/>
  </joint>
  <link name="finger_3_proximal">
    <inertial>
      <origin xyz="0.022 0 0" rpy="0 0 0"/>
      <mass value="0.01"/>
      <inertia ixx="1.0e-6" ixy="0" ixz="0" iyy="3.4e-6" iyz="0" izz="3.2e-6"/>
    </inertial>
    <visual>
      <origin xyz="0.022 0 0" rpy="0 0 0"/>
      <geometry><box size="0.058 0.023 0.026"/></geometry>
      <material name="finger"/>
    </visual>
    <collision>
      <origin xyz="0.022 0 0" rpy="0 0 0"/>
      <geometry><box size="0.058 0.023 0.026"/></geometry>
    </collision>
  </link>
  <joint name="finger_3_tip_joint" type="revolute">
    <parent link="finger_3_proximal"/>
    <child link="finger_3_distal"/>
    <origin xyz="0.044 0 0" rpy="0 0 0.49"/>
    <axis xyz="0 0 1"/>
    <limit lower="0.0" upper="1.51" effort="2.0" velocity="1.0"/>
    <dynamics damping="0.01" friction="0.0"/>
  </joint>
  <link name="finger_3_distal">
    <inertial>
      <origin xyz="0.0225 0 0" rpy="0 0 0"/>
      <mass value="0.01"/>
      <inertia ixx="7.6e-7" ixy="0" ixz="0" iyy="2.7e-6" iyz="0" izz="2.8e-6"/>
    </inertial>
    <visual>
      <origin xyz="0.0225 0 0" rpy="0 0 0"/>
      <geometry><box size="0.053 0.0225 0.020"/></geometry>
      <material name="fingertip"/>
    </visual>
    <collision>
      <origin xyz="0.0225 0 0" rpy="0 0 0"/>
      <geometry><box size="0.053 0.0225 0.020"/></geometry>
    </collision>
  </link>

</robot>
