<!--
  A 6-joint spatial arm under gravity (z up) whose wrist-pitch motor has failed: joint j5
  has no actuator, so it is passive and swings freely (no brake). The five motors (j1 base
  yaw, j2 shoulder pitch, j3 elbow pitch, j4 forearm roll, j6 tool roll) control five task
  coordinates, for example the tool tip's x, y, z and the joints j4, j6, while the wrist
  link swings as a pendulum on j5. Links are rods along their body x axis.
-->
<mujoco model="spatial6_failed">
  <compiler angle="radian" inertiafromgeom="false" autolimits="true"/>
  <option timestep="0.001" integrator="RK4" gravity="0 0 -9.81"/>
  <default>
    <joint damping="0.05" armature="0.01"/>
    <geom contype="0" conaffinity="0" size="0.02"/>
  </default>
  <worldbody>
    <body name="column">
      <joint name="j1" type="hinge" axis="0 0 1"/>
      <inertial pos="0 0 0.15" mass="3.0" diaginertia="0.0235 0.0235 0.0006"/>
      <geom type="capsule" fromto="0 0 0 0 0 0.3"/>
      <body name="upper_arm" pos="0 0 0.3">
        <joint name="j2" type="hinge" axis="0 1 0"/>
        <inertial pos="0.2 0 0" mass="2.0" diaginertia="0.0004 0.0268666666667 0.0268666666667"/>
        <geom type="capsule" fromto="0 0 0 0.4 0 0"/>
        <body name="forearm" pos="0.4 0 0">
          <joint name="j3" type="hinge" axis="0 1 0"/>
          <inertial pos="0.175 0 0" mass="1.5" diaginertia="0.0003 0.0154609375 0.0154609375"/>
          <geom type="capsule" fromto="0 0 0 0.35 0 0"/>
          <body name="wrist" pos="0.35 0 0">
            <joint name="j4" type="hinge" axis="1 0 0"/>
            <inertial pos="0.025 0 0" mass="0.5" diaginertia="0.0001 0.000154166666667 0.000154166666667"/>
            <geom type="capsule" fromto="0 0 0 0.05 0 0"/>
            <body name="hand" pos="0.05 0 0">
              <joint name="j5" type="hinge" axis="0 1 0" armature="0" damping="0.01"/>
              <inertial pos="0.075 0 0" mass="0.6" diaginertia="0.00012 0.001185 0.001185"/>
              <geom type="capsule" fromto="0 0 0 0.15 0 0"/>
              <body name="tool" pos="0.15 0 0">
                <joint name="j6" type="hinge" axis="1 0 0"/>
                <inertial pos="0.05 0.02 0" mass="0.3" diaginertia="0.00006 0.00028 0.00028"/>
                <geom type="capsule" fromto="0 0 0 0.1 0 0"/>
                <site name="tool_tip" pos="0.1 0 0"/>
              </body>
            </body>
          </body>
        </body>
      </body>
    </body>
  </worldbody>
  <actuator>
    <motor name="m1" joint="j1" ctrllimited="true" ctrlrange="-100 100"/>
    <motor name="m2" joint="j2" ctrllimited="true" ctrlrange="-100 100"/>
    <motor name="m3" joint="j3" ctrllimited="true" ctrlrange="-100 100"/>
    <motor name="m4" joint="j4" ctrllimited="true" ctrlrange="-100 100"/>
    <motor name="m6" joint="j6" ctrllimited="true" ctrlrange="-100 100"/>
  </actuator>
</mujoco>
