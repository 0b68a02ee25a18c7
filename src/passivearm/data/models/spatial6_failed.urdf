<?xml version="1.0"?>
<!--
  The 6-joint spatial arm of spatial6_failed.xml in URDF (z up, gravity -z): joint j5's
  motor has failed, so j5 is passive and swings freely (no brake). Rotor inertia (armature
  0.01 kg m^2 on the working joints) has no URDF tag and is given in the <passivearm> block.
-->
<robot name="spatial6_failed">
  <passivearm>
    <joint name="j1" armature="0.01"/>
    <joint name="j2" armature="0.01"/>
    <joint name="j3" armature="0.01"/>
    <joint name="j4" armature="0.01"/>
    <joint name="j5" passive="true" brake="false"/>
    <joint name="j6" armature="0.01"/>
  </passivearm>
  <link name="base"/>
  <link name="column">
    <inertial>
      <origin xyz="0 0 0.15" rpy="0 0 0"/>
      <mass value="3.0"/>
      <inertia ixx="0.0235" ixy="0" ixz="0" iyy="0.0235" iyz="0" izz="0.0006"/>
    </inertial>
  </link>
  <joint name="j1" type="revolute">
    <parent link="base"/>
    <child link="column"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-6.283" upper="6.283" effort="100" velocity="20"/>
    <dynamics damping="0.05" friction="0"/>
  </joint>
  <link name="upper_arm">
    <inertial>
      <origin xyz="0.2 0 0" rpy="0 0 0"/>
      <mass value="2.0"/>
      <inertia ixx="0.0004" ixy="0" ixz="0" iyy="0.0268666666667" iyz="0" izz="0.0268666666667"/>
    </inertial>
  </link>
  <joint name="j2" type="revolute">
    <parent link="column"/>
    <child link="upper_arm"/>
    <origin xyz="0 0 0.3" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-6.283" upper="6.283" effort="100" velocity="20"/>
    <dynamics damping="0.05" friction="0"/>
  </joint>
  <link name="forearm">
    <inertial>
      <origin xyz="0.175 0 0" rpy="0 0 0"/>
      <mass value="1.5"/>
      <inertia ixx="0.0003" ixy="0" ixz="0" iyy="0.0154609375" iyz="0" izz="0.0154609375"/>
    </inertial>
  </link>
  <joint name="j3" type="revolute">
    <parent link="upper_arm"/>
    <child link="forearm"/>
    <origin xyz="0.4 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-6.283" upper="6.283" effort="100" velocity="20"/>
    <dynamics damping="0.05" friction="0"/>
  </joint>
  <link name="wrist">
    <inertial>
      <origin xyz="0.025 0 0" rpy="0 0 0"/>
      <mass value="0.5"/>
      <inertia ixx="0.0001" ixy="0" ixz="0" iyy="0.000154166666667" iyz="0" izz="0.000154166666667"/>
    </inertial>
  </link>
  <joint name="j4" type="revolute">
    <parent link="forearm"/>
    <child link="wrist"/>
    <origin xyz="0.35 0 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-6.283" upper="6.283" effort="100" velocity="20"/>
    <dynamics damping="0.05" friction="0"/>
  </joint>
  <link name="hand">
    <inertial>
      <origin xyz="0.075 0 0" rpy="0 0 0"/>
      <mass value="0.6"/>
      <inertia ixx="0.00012" ixy="0" ixz="0" iyy="0.001185" iyz="0" izz="0.001185"/>
    </inertial>
  </link>
  <joint name="j5" type="revolute">
    <parent link="wrist"/>
    <child link="hand"/>
    <origin xyz="0.05 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-6.283" upper="6.283" effort="100" velocity="20"/>
    <dynamics damping="0.01" friction="0"/>
  </joint>
  <link name="tool">
    <inertial>
      <origin xyz="0.05 0.02 0" rpy="0 0 0"/>
      <mass value="0.3"/>
      <inertia ixx="6e-05" ixy="0" ixz="0" iyy="0.00028" iyz="0" izz="0.00028"/>
    </inertial>
  </link>
  <joint name="j6" type="revolute">
    <parent link="hand"/>
    <child link="tool"/>
    <origin xyz="0.15 0 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-6.283" upper="6.283" effort="100" velocity="20"/>
    <dynamics damping="0.05" friction="0"/>
  </joint>
  <link name="tool_tip"/>
  <joint name="tool_tip_fixed" type="fixed">
    <parent link="tool"/>
    <child link="tool_tip"/>
    <origin xyz="0.1 0 0" rpy="0 0 0"/>
  </joint>
</robot>
