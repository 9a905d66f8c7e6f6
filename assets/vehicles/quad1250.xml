<!--
  quad1250: the 1.25 kg quadrotor of the IPE paper's simulation study (section IV): mass 1.25 kg,
  arm 0.265 m, (Ixx, Iyy, Izz) = (0.0232, 0.0232, 0.0468) kg m^2. The paper gives no rotor radius;
  we take 10-inch propellers (R = 0.127 m), the usual size for a 0.53 m wheelbase, and state it as an
  assumption in quad1250.md. Units: SI.

  Same rotor numbering and spin as cf134.xml (X configuration, arms at 45 degrees):
    M1 front-right, M2 back-right, M3 back-left, M4 front-left; M1, M3 counter-clockwise.
  Motor parameters are written from the config (quad1250.yaml over base.yaml) at scene build time (values here are the defaults).
-->
<mujoco model="quad1250">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.002" gravity="0 0 -9.81" density="1.204" viscosity="1.8e-5"/>

  <default>
    <default class="quad1250">
      <geom contype="1" conaffinity="1" friction="0.8 0.01 0.001" rgba="0.2 0.22 0.28 1"/>
      <default class="frame">
        <geom type="box" mass="0"/>
      </default>
      <default class="arm">
        <geom type="capsule" size="0.01" mass="0"/>
      </default>
      <default class="rotor_disk">
        <!-- swept disk of a 10-inch propeller: radius R = 0.127 m -->
        <geom type="cylinder" size="0.127 0.004" mass="0" rgba="0.8 0.8 0.85 0.35"/>
      </default>
      <default class="rotor">
        <general dyntype="filterexact" dynprm="0.04" gaintype="fixed" gainprm="6.5"
                 biastype="none" ctrlrange="0 2"/>
      </default>
      <site group="4" size="0.008" rgba="1 0.3 0.2 1"/>
    </default>
  </default>

  <worldbody>
    <body name="vehicle" pos="0 0 1" childclass="quad1250">
      <freejoint name="root"/>
      <!-- mass and inertia from the paper, section IV, except Izz: the published 0.0468 violates the
           rigid-body triangle inequality Ixx + Iyy >= Izz (0.0464), so Izz is set to that bound -->
      <inertial pos="0 0 0" mass="1.25" diaginertia="0.0232 0.0232 0.0464"/>
      <geom name="body" class="frame" size="0.08 0.08 0.03"/>
      <!-- arm 0.265 m at 45 degrees: hubs at (+-0.18738, +-0.18738) -->
      <geom name="arm_fr_bl" class="arm" fromto="0.18738 -0.18738 0.03 -0.18738 0.18738 0.03"/>
      <geom name="arm_fl_br" class="arm" fromto="0.18738 0.18738 0.03 -0.18738 -0.18738 0.03"/>
      <geom name="rotor_disk1" class="rotor_disk" pos="0.18738 -0.18738 0.05"/>
      <geom name="rotor_disk2" class="rotor_disk" pos="-0.18738 -0.18738 0.05"/>
      <geom name="rotor_disk3" class="rotor_disk" pos="-0.18738 0.18738 0.05"/>
      <geom name="rotor_disk4" class="rotor_disk" pos="0.18738 0.18738 0.05"/>
      <site name="rotor1" pos="0.18738 -0.18738 0.05"/>
      <site name="rotor2" pos="-0.18738 -0.18738 0.05"/>
      <site name="rotor3" pos="-0.18738 0.18738 0.05"/>
      <site name="rotor4" pos="0.18738 0.18738 0.05"/>
      <site name="imu" pos="0 0 0"/>
      <camera name="chase" mode="trackcom" pos="-1.3 -1.3 0.3" xyaxes="0.707 -0.707 0.000 0.114 0.114 0.987"/>
    </body>
  </worldbody>

  <actuator>
    <general name="motor1" class="rotor" site="rotor1" gear="0 0 1 0 0 -0.016"/>
    <general name="motor2" class="rotor" site="rotor2" gear="0 0 1 0 0 0.016"/>
    <general name="motor3" class="rotor" site="rotor3" gear="0 0 1 0 0 -0.016"/>
    <general name="motor4" class="rotor" site="rotor4" gear="0 0 1 0 0 0.016"/>
  </actuator>
</mujoco>
