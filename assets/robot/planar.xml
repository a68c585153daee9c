<!--
  mjsocial idealised planar robot (base="planar"), for ablating the wheel/contact physics.

  Same collision bumper and column, chassis, mast, head, site and depth camera as diffdrive.xml (keep the
  two in sync; a test checks it). Instead of wheels the base body has three joints in world axes: slide "x",
  slide "y" and hinge "yaw". Velocity actuators servo the body-frame twist directly: "forward" and
  "lateral" act through the chassis-centre site (their gear is along the site's own x and y axes, so the
  command is in the robot frame however the robot is turned), "yaw" on the hinge. The base is held at
  floor height (no z joint, no wheel contacts); it still collides with walls and people through its
  collision bumper and column.

  Frames and units: as diffdrive.xml (robot x forward, y left, z up; metres, kg, s, radians).
-->
<mujoco model="mjsocial_planar">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.016666666666666666" integrator="implicitfast" cone="elliptic" impratio="10"/>

  <default>
    <default class="robot">
      <geom group="2" contype="1" conaffinity="3" friction="0.6 0.005 0.0001"/>
      <joint damping="0" armature="0"/>
      <default class="visual">
        <geom contype="0" conaffinity="0" mass="0"/>
      </default>
      <default class="wheel_visual">
        <geom type="sphere" size="0.1" contype="0" conaffinity="0" mass="0" rgba="0.1 0.1 0.1 1"/>
      </default>
    </default>
  </default>

  <worldbody>
    <body name="base" childclass="robot">
      <joint name="x" type="slide" axis="1 0 0"/>
      <joint name="y" type="slide" axis="0 1 0"/>
      <joint name="yaw" type="hinge" axis="0 0 1"/>
      <inertial pos="0 0 0.1" mass="29" diaginertia="0.5 0.5 0.87"/>
      <!-- What collides: the same bumper (friction 0.3, 0.1-0.4 m) and column (0.4-1.3 m, r 0.245) as
           diffdrive.xml's, which says why. Invisible (alpha 0); the chassis, mast and head below are what is
           drawn. -->
      <geom name="bumper" type="cylinder" size="0.25 0.15" pos="0 0 0.25" friction="0.3 0.005 0.0001"
            priority="2" rgba="0 0 0 0"/>
      <geom name="column" type="cylinder" size="0.245 0.45" pos="0 0 0.85" rgba="0 0 0 0"/>
      <geom name="chassis" class="visual" type="cylinder" size="0.25 0.2" pos="0 0 0.3" rgba="0.85 0.45 0.1 1"/>
      <geom name="mast" class="visual" type="cylinder" size="0.04 0.36" pos="0 0 0.86" rgba="0.3 0.3 0.3 1"/>
      <geom name="head" class="visual" type="box" size="0.05 0.1 0.05" pos="0 0 1.25" rgba="0.2 0.2 0.25 1"/>
      <geom name="left_wheel_visual" class="wheel_visual" pos="0 0.15 0.1"/>
      <geom name="right_wheel_visual" class="wheel_visual" pos="0 -0.15 0.1"/>
      <site name="centre" pos="0 0 0.3" size="0.02" group="2"/>
      <camera name="depth" pos="0 0 1.25" xyaxes="0 -1 0 0 0 1" fovy="90"/>
    </body>
  </worldbody>

  <actuator>
    <!-- ctrl: forward / lateral speed [m/s] in the robot frame, yaw rate [rad/s] -->
    <velocity name="forward" site="centre" gear="1 0 0 0 0 0" kv="2000" ctrlrange="-2 2" forcerange="-600 600"/>
    <velocity name="lateral" site="centre" gear="0 1 0 0 0 0" kv="2000" ctrlrange="-2 2" forcerange="-600 600"/>
    <velocity name="yaw" joint="yaw" kv="50" ctrlrange="-3 3" forcerange="-40 40"/>
  </actuator>
</mujoco>
