<?xml version="1.0"?>
<!--
  A passive-wrist arm in the class of the paper's Achilles (a modified Haption Virtuose 3D):
  three actuated revolute joints place the wrist point; a passive spherical wrist of three
  revolute joints whose axes meet at the wrist point carries a rigid 40 cm instrument (5 mm shaft).

  Frames: world z up. The base sits 0.45 m behind the fulcrum (world origin) so that the wrist
  covers the paper's experiments: the 15 cm circle 25 cm above the fulcrum and the haptic wall
  gesture down to about 5 cm above it. Link lengths 0.35 + 0.35 m, masses of a device of that
  class (aluminium tubes, motors in the base).

  Wrist axes: x (w_roll_x), then y (w_pitch_y), then the shaft (w_spin). With the instrument
  along -z at zero, the direction's parametrisation is singular only for a horizontal instrument
  along x, far from the vertical start of the paper's wall experiment.

  Damping and friction of the wrist joints are the potentiometer bearings' (small); rapier3d-urdf
  ignores <dynamics>, fulcrum applies them itself.
-->
<robot name="achilles">
  <link name="base">
    <inertial>
      <origin xyz="0 0 0.05"/>
      <mass value="6.0"/>
      <inertia ixx="0.03" iyy="0.03" izz="0.03" ixy="0" ixz="0" iyz="0"/>
    </inertial>
    <collision><origin xyz="0 0 0.05"/><geometry><box size="0.2 0.2 0.1"/></geometry></collision>
  </link>

  <joint name="j_yaw" type="revolute">
    <parent link="base"/><child link="turret"/>
    <origin xyz="0 0 0.1"/>
    <axis xyz="0 0 1"/>
    <limit lower="-1.5708" upper="1.5708" effort="20" velocity="3"/>
    <dynamics damping="0.05" friction="0.0"/>
  </joint>
  <link name="turret">
    <inertial>
      <origin xyz="0 0 0.075"/>
      <mass value="1.5"/>
      <inertia ixx="0.004" iyy="0.004" izz="0.003" ixy="0" ixz="0" iyz="0"/>
    </inertial>
    <collision><origin xyz="0 0 0.075"/><geometry><cylinder radius="0.06" length="0.15"/></geometry></collision>
  </link>

  <joint name="j_shoulder" type="revolute">
    <parent link="turret"/><child link="upper_arm"/>
    <origin xyz="0 0 0.15"/>
    <axis xyz="0 1 0"/>
    <limit lower="-1.2" upper="1.6" effort="20" velocity="3"/>
    <dynamics damping="0.05" friction="0.0"/>
  </joint>
  <link name="upper_arm">
    <inertial>
      <origin xyz="0.175 0 0"/>
      <mass value="0.8"/>
      <inertia ixx="0.0004" iyy="0.0085" izz="0.0085" ixy="0" ixz="0" iyz="0"/>
    </inertial>
    <collision><origin xyz="0.175 0 0" rpy="0 1.5708 0"/><geometry><cylinder radius="0.02" length="0.35"/></geometry></collision>
  </link>

  <joint name="j_elbow" type="revolute">
    <parent link="upper_arm"/><child link="forearm"/>
    <origin xyz="0.35 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.6" upper="2.6" effort="15" velocity="3"/>
    <dynamics damping="0.05" friction="0.0"/>
  </joint>
  <link name="forearm">
    <inertial>
      <origin xyz="0.175 0 0"/>
      <mass value="0.5"/>
      <inertia ixx="0.0002" iyy="0.0052" izz="0.0052" ixy="0" ixz="0" iyz="0"/>
    </inertial>
    <collision><origin xyz="0.175 0 0" rpy="0 1.5708 0"/><geometry><cylinder radius="0.015" length="0.35"/></geometry></collision>
  </link>

  <!-- Passive spherical wrist: all three axes pass through the wrist point at the forearm's end. -->
  <joint name="w_roll_x" type="revolute">
    <parent link="forearm"/><child link="wrist_outer"/>
    <origin xyz="0.35 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-1.5" upper="1.5" effort="0" velocity="20"/>
    <dynamics damping="0.0005" friction="0.0005"/>
  </joint>
  <link name="wrist_outer">
    <inertial>
      <origin xyz="0 0 0"/>
      <mass value="0.04"/>
      <inertia ixx="1e-5" iyy="1e-5" izz="1e-5" ixy="0" ixz="0" iyz="0"/>
    </inertial>
  </link>

  <joint name="w_pitch_y" type="revolute">
    <parent link="wrist_outer"/><child link="wrist_inner"/>
    <origin xyz="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-1.5" upper="1.5" effort="0" velocity="20"/>
    <dynamics damping="0.0005" friction="0.0005"/>
  </joint>
  <link name="wrist_inner">
    <inertial>
      <origin xyz="0 0 0"/>
      <mass value="0.03"/>
      <inertia ixx="5e-6" iyy="5e-6" izz="5e-6" ixy="0" ixz="0" iyz="0"/>
    </inertial>
  </link>

  <joint name="w_spin" type="continuous">
    <parent link="wrist_inner"/><child link="instrument"/>
    <origin xyz="0 0 0"/>
    <axis xyz="0 0 -1"/>
    <dynamics damping="0.0005" friction="0.0005"/>
  </joint>
  <!-- 40 cm shaft along -z from the wrist point, 5 mm diameter, plus a 3 cm handle above it. -->
  <link name="instrument">
    <inertial>
      <origin xyz="0 0 -0.16"/>
      <mass value="0.09"/>
      <inertia ixx="0.0014" iyy="0.0014" izz="3e-7" ixy="0" ixz="0" iyz="0"/>
    </inertial>
    <collision><origin xyz="0 0 -0.2"/><geometry><cylinder radius="0.0025" length="0.4"/></geometry></collision>
  </link>
</robot>
