<!--
  Arai & Tachi (1991), section 4: a horizontal 2-DOF arm. Joint phi is active (the motor
  below), joint psi has no actuator, so it is passive; the one-joint equality "psi_brake" is
  its holding brake (inactive: released). Uniform rods m1 = 2.0 kg, m2 = 1.0 kg, L = 0.3 m,
  CoM at L/2, inertia about the CoM m L^2/12 about z. Rotor inertia J_M = 0.24 kg m^2 is the
  armature of phi and D1 = 2.2 N m s/rad its damping. The arm turns about z with gravity along
  -z, so gravity does no work.
-->
<mujoco model="arai_tachi_1991">
  <compiler angle="radian" inertiafromgeom="false" autolimits="true"/>
  <option timestep="0.001" integrator="RK4" gravity="0 0 -9.81"/>
  <worldbody>
    <body name="link1" pos="0 0 0">
      <joint name="phi" type="hinge" axis="0 0 1" armature="0.24" damping="2.2"/>
      <inertial pos="0.15 0 0" mass="2.0" diaginertia="0.0001 0.015 0.015"/>
      <geom type="capsule" fromto="0 0 0 0.3 0 0" size="0.01" contype="0" conaffinity="0"/>
      <body name="link2" pos="0.3 0 0">
        <joint name="psi" type="hinge" axis="0 0 1"/>
        <inertial pos="0.15 0 0" mass="1.0" diaginertia="0.0001 0.0075 0.0075"/>
        <geom type="capsule" fromto="0 0 0 0.3 0 0" size="0.01" contype="0" conaffinity="0"/>
        <site name="tip" pos="0.3 0 0"/>
      </body>
    </body>
  </worldbody>
  <actuator>
    <motor name="phi_motor" joint="phi"/>
  </actuator>
  <equality>
    <joint name="psi_brake" joint1="psi" active="false"/>
  </equality>
</mujoco>
