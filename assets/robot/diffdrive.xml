<!--
  mjsocial differential-drive robot (base="diffdrive").

  Frames: the body "base" has its origin on the floor below the chassis centre when the robot rests on
  its wheels; robot x forward, y left, z up. Units: metres, kilograms, seconds, radians (fovy: degrees).

  Moves only through its two wheels and contact physics (free joint). Loaded by
  mjsocial.robot.add_robot(), which attaches it under a name prefix ("robot/" by default) and documents
  the collision bits (contype/conaffinity):
    bumper, column       contype=1 conaffinity=3  (collide with the scene, bit 1, and with humans, bit 2)
    wheels, casters,     contype=1 conaffinity=1  (collide with the floor and the scene only)
      outriggers
    chassis, mast, head  contype=0 conaffinity=0  (drawn only; the invisible bumper and column hold them)
  All geoms are in group 2 (GROUP_ROBOT), hidden from the robot's own depth camera.

  Calibration (tests/robot), for a 1/60 s timestep (15 steps per 0.25 s control step): 29 kg, centre of
  mass 0.1 m up on the wheel axle; sphere wheels r = 0.1 m, track 0.3 m, friction 1 (MuJoCo takes the larger
  of two geoms' friction, and the floor's is 1 too: a lower value here changes nothing), with stiff contacts
  (solimp 0.99 0.999, averaged with the floor's); velocity servos kv = 10 N m s with a 7 N m torque
  limit (about 4 m/s^2: more makes the wheels spin out as the load shifts onto a caster). With the
  values tuned for a 10 ms step (kv = 20, MuJoCo's default solimp) a 10 s arc at 1 m/s and -1.5 rad/s
  ends 4.7 deg off the ideal unicycle at this timestep; 3.8 deg with either change alone, 2.8 deg with
  both. The frictionless casters sit 2 mm above the floor (the robot rests on its wheels and tips onto a
  caster when it brakes or accelerates); four outrigger skids (friction 0.3) 5 mm above it catch a roll.

  Depth camera: 1.25 m above the floor on the robot's vertical axis, looking along +x with image-up = +z.
  fovy is the vertical field of view; 90 deg gives hfov 90 deg for a square image. For a W x H image set
  fovy = 2 * atan(tan(hfov / 2) * H / W) (see mjsocial.robot.model.camera_fovy_deg).
-->
<mujoco model="mjsocial_diffdrive">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.016666666666666666" integrator="implicitfast" cone="elliptic" impratio="10"/>

  <default>
    <default class="robot">
      <geom group="2" contype="1" conaffinity="3" friction="0.6 0.005 0.0001"/>
      <default class="visual">
        <geom contype="0" conaffinity="0" mass="0"/>
      </default>
      <default class="wheel">
        <geom type="sphere" size="0.1" mass="1.5" contype="1" conaffinity="1"
              friction="1.0 0.005 0.0001" solimp="0.99 0.999 0.001" rgba="0.1 0.1 0.1 1"/>
        <joint type="hinge" axis="0 1 0" damping="0" armature="0.02"/>
      </default>
      <default class="caster">
        <!-- frictionless point support: priority makes its condim=1 / zero friction win in every pair -->
        <geom type="sphere" size="0.03" contype="1" conaffinity="1" condim="1" priority="1"
              friction="0 0 0" mass="0" rgba="0.6 0.6 0.6 1"/>
      </default>
      <!-- Outriggers: plastic skid pads (friction 0.3; priority makes it win against the floor and the
           hulls), 5 mm above the floor, flush with the chassis. Untouched while the robot drives freely (it
           rocks onto the casters, 2 mm up, first: at 4 mm, hard speed changes of continuous actions pitched
           it onto the skids in 14 of 1000 random twists on open floor; at 5 mm in none), they catch a
           sideways roll over the edge from a caster to a wheel, 0.12 m from the centre of mass, which
           oblique hits at 1 m/s started (tilts up to 28 deg in eval.benchmarks.walls). They touch walls
           and furniture the robot pushes, and pushing a high edge tips it back onto the rear ones: their
           friction damps the yawing to and fro that follows (see the bumper), which frictionless supports
           let run to +-40 deg and more. -->
      <default class="outrigger">
        <geom type="sphere" size="0.03" contype="1" conaffinity="1" condim="3" priority="1"
              friction="0.3 0.005 0.0001" mass="0" rgba="0.6 0.6 0.6 1"/>
      </default>
    </default>
  </default>

  <worldbody>
    <body name="base" childclass="robot">
      <freejoint name="free"/>
      <!-- 26 kg chassis + 2 x 1.5 kg wheels = 29 kg; centre of mass low, on the wheel axis -->
      <inertial pos="0 0 0.1" mass="26" diaginertia="0.5 0.5 0.81"/>
      <!-- What collides: the column the navigation map keeps clear, radius 0.25 m from 0.1 m (the chassis'
           underside: lower geometry counts as floor) to ROBOT_HEIGHT 1.3 m, in two parts (the upper 5 mm
           narrower). Invisible (alpha 0); the chassis, mast and head below are what is drawn. With only the
           chassis and a thin mast colliding, the chassis went under table tops the map counts as blocked,
           and the mast, hitting their edge, spun the robot.
           - bumper, 0.1-0.4 m: a plastic bumper, friction 0.3; priority makes its friction win against the
             hulls' 1 (MuJoCo otherwise takes the larger). Pressed against a wall at an angle with friction 1,
             the robot jammed: the wheel pushing on pressed it harder into the wall, and no TURN freed it
             (`python -m eval.benchmarks.walls`). It stops at 0.4 m because above that height full thrust
             against an edge (2 x 7 N m / 0.1 m) would tip the robot back onto its rear supports (weight
             285 N x 0.21 m): on a low-friction contact it then rocks and yaws to and fro.
           - column, 0.4-1.3 m: friction 1 against the hulls and the floor (MuJoCo's larger of the two), and
             5 mm narrower than the bumper, so that a wall is pressed by the bumper: of the same radius, the
             column's lower rim pressed it too, and held most of the robots still jammed (val: 66 of 433
             pushed trials could not turn 60 %, 26 either way; now 31 and 13). The robot still tips back
             against an edge it presses that high, onto its rear caster and, at higher edges, its rear
             skids, and at some heights it still turns or swings in yaw (`python -m eval.benchmarks.edges`:
             8 of 38 cases swing more than 10 deg, at most 38 deg, at 0.40, 0.70-0.85 and 1.10-1.20 m,
             tilting at most 3.6 deg; before the bumper and skids 15 did, by up to 141 deg, tilting up to
             24.5 deg). -->
      <geom name="bumper" type="cylinder" size="0.25 0.15" pos="0 0 0.25" friction="0.3 0.005 0.0001"
            priority="2" rgba="0 0 0 0"/>
      <geom name="column" type="cylinder" size="0.245 0.45" pos="0 0 0.85" rgba="0 0 0 0"/>
      <geom name="chassis" class="visual" type="cylinder" size="0.25 0.2" pos="0 0 0.3" rgba="0.85 0.45 0.1 1"/>
      <geom name="mast" class="visual" type="cylinder" size="0.04 0.36" pos="0 0 0.86" rgba="0.3 0.3 0.3 1"/>
      <geom name="head" class="visual" type="box" size="0.05 0.1 0.05" pos="0 0 1.25" rgba="0.2 0.2 0.25 1"/>
      <geom name="caster_front" class="caster" pos="0.21 0 0.032"/>
      <geom name="caster_rear" class="caster" pos="-0.21 0 0.032"/>
      <geom name="outrigger_front_left" class="outrigger" pos="0.17 0.14 0.035"/>
      <geom name="outrigger_front_right" class="outrigger" pos="0.17 -0.14 0.035"/>
      <geom name="outrigger_rear_left" class="outrigger" pos="-0.17 0.14 0.035"/>
      <geom name="outrigger_rear_right" class="outrigger" pos="-0.17 -0.14 0.035"/>
      <site name="centre" pos="0 0 0.3" size="0.02" group="2"/>
      <camera name="depth" pos="0 0 1.25" xyaxes="0 -1 0 0 0 1" fovy="90"/>
      <body name="left_wheel" pos="0 0.15 0.1">
        <joint name="left_wheel" class="wheel"/>
        <geom name="left_wheel" class="wheel"/>
      </body>
      <body name="right_wheel" pos="0 -0.15 0.1">
        <joint name="right_wheel" class="wheel"/>
        <geom name="right_wheel" class="wheel"/>
      </body>
    </body>
  </worldbody>

  <actuator>
    <!-- ctrl: wheel angular velocity [rad/s]; positive rolls the robot forward -->
    <velocity name="left_wheel" joint="left_wheel" kv="10" ctrlrange="-15 15" forcerange="-7 7"/>
    <velocity name="right_wheel" joint="right_wheel" kv="10" ctrlrange="-15 15" forcerange="-7 7"/>
  </actuator>
</mujoco>
