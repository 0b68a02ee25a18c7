<!--
  A horizontal planar 3-link arm: joints j1 and j2 are active (motors), joint j3 is passive
  with a holding brake (the one-joint equality j3_brake). With two motors the tip's x and y
  are controlled while link 3 swings as the coupling dictates (the "second-order
  nonholonomic" case of docs/method.md section 7). Uniform rods about z; gravity along -z does
  no work.
-->
<mujoco model="planar3_rrp">
  <compiler angle="radian" inertiafromgeom="false" autolimits="true"/>
  <option timestep="0.001" integrator="RK4" gravity="0 0 -9.81"/>
  <worldbody>
    <body name="link1">
      <joint name="j1" type="hinge" axis="0 0 1" armature="0.05" damping="0.5"/>
      <inertial pos="0.15 0 0" mass="1.5" diaginertia="0.0001 0.01125 0.01125"/>
      <geom type="capsule" fromto="0 0 0 0.3 0 0" size="0.01" contype="0" conaffinity="0"/>
      <body name="link2" pos="0.3 0 0">
        <joint name="j2" type="hinge" axis="0 0 1" armature="0.02" damping="0.2"/>
        <inertial pos="0.125 0 0" mass="1.0" diaginertia="0.0001 0.00520833333333 0.00520833333333"/>
        <geom type="capsule" fromto="0 0 0 0.25 0 0" size="0.01" contype="0" conaffinity="0"/>
        <body name="link3" pos="0.25 0 0">
          <joint name="j3" type="hinge" axis="0 0 1"/>
          <inertial pos="0.1 0 0" mass="0.5" diaginertia="0.0001 0.00166666666667 0.00166666666667"/>
          <geom type="capsule" fromto="0 0 0 0.2 0 0" size="0.01" contype="0" conaffinity="0"/>
          <site name="tip" pos="0.2 0 0"/>
        </body>
      </body>
    </body>
  </worldbody>
  <actuator>
    <motor name="m1" joint="j1"/>
    <motor name="m2" joint="j2"/>
  </actuator>
  <equality>
    <joint name="j3_brake" joint1="j3" active="false"/>
  </equality>
</mujoco>
