<?xml version="1.0"?>
<!--
  Arai & Tachi (1991), section 4: a horizontal 2-DOF arm. Joint phi (active, DC motor through
  a harmonic drive) and joint psi (passive, electromagnetic holding brake). Uniform rods:
  m1 = 2.0 kg, m2 = 1.0 kg, L = 0.3 m, CoM at L/2, inertia about the CoM m L^2/12 (about z;
  the small x inertia is only there to keep the inertia tensor physical and never enters the
  planar dynamics). The arm turns about z and gravity is along -z, so gravity does no work.
  Rotor inertia J_M = 0.24 kg m^2 has no URDF tag: it is in the <passivearm> block below,
  which URDF parsers ignore and passivearm.model.urdf.load_urdf reads.
-->
<robot name="arai_tachi_1991">
  <passivearm>
    <joint name="phi" armature="0.24"/>
    <joint name="psi" passive="true" brake="true"/>
  </passivearm>

  <link name="base"/>

  <link name="link1">
    <inertial>
      <origin xyz="0.15 0 0" rpy="0 0 0"/>
      <mass value="2.0"/>
      <inertia ixx="0.0001" ixy="0" ixz="0" iyy="0.015" iyz="0" izz="0.015"/>
    </inertial>
  </link>

  <joint name="phi" type="continuous">
    <parent link="base"/>
    <child link="link1"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <dynamics damping="2.2" friction="0.0"/>
  </joint>

  <link name="link2">
    <inertial>
      <origin xyz="0.15 0 0" rpy="0 0 0"/>
      <mass value="1.0"/>
      <inertia ixx="0.0001" ixy="0" ixz="0" iyy="0.0075" iyz="0" izz="0.0075"/>
    </inertial>
  </link>

  <joint name="psi" type="continuous">
    <parent link="link1"/>
    <child link="link2"/>
    <origin xyz="0.3 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <dynamics damping="0.0" friction="0.0"/>
  </joint>

  <link name="tip"/>

  <joint name="tip_fixed" type="fixed">
    <parent link="link2"/>
    <child link="tip"/>
    <origin xyz="0.3 0 0" rpy="0 0 0"/>
  </joint>
</robot>
