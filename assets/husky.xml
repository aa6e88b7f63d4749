<!--
  A skid-steer, four-wheel robot with the public dimensions of a Clearpath Husky A200.

  Body: 0.99 m long (bumpers included) x 0.67 m wide (wheels included), 0.39 m high, 50 kg in all,
  13 cm ground clearance. Wheels: radius 0.165 m, 0.115 m wide, wheelbase 0.512 m, track 0.555 m.

  Wheels are velocity servos (MuJoCo velocity actuators, i.e. dampers towards the commanded wheel
  speed; stable with a high kv under the implicitfast integrator) with a torque limit of 30 N m
  each. That is more than the ground can take: a wheel carrying a quarter of the 490 N weight
  slips at 0.8 * 122 N * 0.165 m = 16 N m on friction 0.8, so traction, not torque, limits the
  robot, as on the real one. Spinning wheels are also what lets a skid-steer turn: with less
  torque (15 N m was tried) the robot cannot scrub its wheels sideways and stalls in bends.
  Traction caps climbing at atan(0.8) = 39 deg on a plane; the robot tips over backwards at
  about 45 deg (centre of mass 0.25 m up, half wheelbase 0.256 m). A 45 deg incline is therefore
  impassable, and so is a rock much taller than the 13 cm ground clearance or the 0.165 m wheel
  radius: the bumpers hang up on it.

  The base never sleeps (sleep="never"): scenes enable MuJoCo's sleeping so that the poses of
  static rocks are computed once, and a sleeping robot would ignore its wheels.

  Every name here is listed in sim/constants.py; code looks ids up by those names. The robot is
  attached to a scene by sim/robot.py; this file also compiles on its own (the robot then falls
  forever, as there is no ground).
-->
<mujoco model="husky">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.005" integrator="implicitfast"/>

  <default>
    <default class="husky">
      <geom contype="1" conaffinity="1" condim="3" friction="0.8 0.005 0.0001"/>
      <default class="wheel">
        <geom type="cylinder" size="0.165 0.0575" quat="0.70710678 0.70710678 0 0" mass="2.5"
              rgba="0.1 0.1 0.1 1"/>
        <joint type="hinge" axis="0 1 0" damping="0.05" armature="0.02" frictionloss="0.1"/>
      </default>
      <default class="drive">
        <!-- ctrl: wheel speed, rad/s (7 rad/s = 1.16 m/s); force: wheel torque, N m. -->
        <velocity kv="60" ctrlrange="-7 7" forcerange="-30 30"/>
      </default>
    </default>
  </default>

  <worldbody>
    <body name="base_link" pos="0 0 0.26" childclass="husky" sleep="never">
      <freejoint name="root"/>
      <!-- The chassis: 0.99 x 0.40 x 0.26 m box from 0.13 m to 0.39 m above the ground. -->
      <geom name="chassis" type="box" size="0.495 0.2 0.13" mass="40" rgba="0.95 0.75 0.1 1"/>
      <geom name="top_plate" type="box" size="0.3 0.19 0.005" pos="0 0 0.135" contype="0"
            conaffinity="0" mass="0" rgba="0.15 0.15 0.15 1"/>
      <site name="imu" pos="0 0 0" size="0.02" rgba="1 0 0 1"/>
      <camera name="chase" pos="-3 0 1.5" xyaxes="0 -1 0 0.4 0 1" mode="trackcom"/>
      <body name="front_left_wheel_link" pos="0.256 0.2775 -0.095">
        <joint name="front_left_wheel" class="wheel"/>
        <geom name="front_left_wheel" class="wheel"/>
      </body>
      <body name="front_right_wheel_link" pos="0.256 -0.2775 -0.095">
        <joint name="front_right_wheel" class="wheel"/>
        <geom name="front_right_wheel" class="wheel"/>
      </body>
      <body name="rear_left_wheel_link" pos="-0.256 0.2775 -0.095">
        <joint name="rear_left_wheel" class="wheel"/>
        <geom name="rear_left_wheel" class="wheel"/>
      </body>
      <body name="rear_right_wheel_link" pos="-0.256 -0.2775 -0.095">
        <joint name="rear_right_wheel" class="wheel"/>
        <geom name="rear_right_wheel" class="wheel"/>
      </body>
    </body>
  </worldbody>

  <actuator>
    <velocity name="front_left" class="drive" joint="front_left_wheel"/>
    <velocity name="front_right" class="drive" joint="front_right_wheel"/>
    <velocity name="rear_left" class="drive" joint="rear_left_wheel"/>
    <velocity name="rear_right" class="drive" joint="rear_right_wheel"/>
  </actuator>

  <sensor>
    <accelerometer name="imu_accel" site="imu"/>
    <gyro name="imu_gyro" site="imu"/>
    <framequat name="imu_quat" objtype="site" objname="imu"/>
    <velocimeter name="imu_vel" site="imu"/>
    <jointvel name="front_left_wheel_vel" joint="front_left_wheel"/>
    <jointvel name="front_right_wheel_vel" joint="front_right_wheel"/>
    <jointvel name="rear_left_wheel_vel" joint="rear_left_wheel"/>
    <jointvel name="rear_right_wheel_vel" joint="rear_right_wheel"/>
    <actuatorfrc name="front_left_torque" actuator="front_left"/>
    <actuatorfrc name="front_right_torque" actuator="front_right"/>
    <actuatorfrc name="rear_left_torque" actuator="rear_left"/>
    <actuatorfrc name="rear_right_torque" actuator="rear_right"/>
  </sensor>
</mujoco>
