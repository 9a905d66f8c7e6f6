<!--
  cf134: the 134 g, 3-inch-propeller quadrotor of the IPE paper (section V), flown by a
  Crazyflie 2.0 flight controller. Units: SI (m, kg, s, N). Parameters and their sources are
  listed in cf134.md beside this file.

  Rotor numbering follows the Crazyflie convention (seen from above, x forward, y left):
    M1 front-right (+x, -y)   M4 front-left (+x, +y)
    M2 back-right  (-x, -y)   M3 back-left  (-x, +y)
  M1 and M3 spin counter-clockwise, M2 and M4 clockwise; a rotor's reaction torque on the
  body opposes its spin, hence the sign of the sixth gear entry.

  Motor time constant (dynprm), maximum thrust (gainprm) and yaw-torque ratio (gear magnitude)
  are written from the config (base.yaml) when ipe_gym builds a scene, so the YAML is their one source; the
  values below are the same defaults, so this file also loads and hovers on its own.
-->
<mujoco model="cf134">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.002" gravity="0 0 -9.81" density="1.204" viscosity="1.8e-5"/>

  <default>
    <default class="cf134">
      <geom contype="1" conaffinity="1" friction="0.8 0.01 0.001" rgba="0.15 0.15 0.17 1"/>
      <default class="frame">
        <!-- collision and visual geometry; the mass lives in <inertial> below -->
        <geom type="box" mass="0"/>
      </default>
      <default class="arm">
        <geom type="capsule" size="0.004" mass="0"/>
      </default>
      <default class="rotor_disk">
        <!-- swept disk of a 3-inch propeller: radius R = 0.0381 m, 4 mm thick -->
        <geom type="cylinder" size="0.0381 0.002" mass="0" rgba="0.8 0.8 0.85 0.35"/>
      </default>
      <default class="rotor">
        <!-- ctrl is the thrust fraction T/T_max after the IPE factor (see ipe_gym.physics.motors);
             act follows it with a first-order lag (filterexact: exact discretisation). -->
        <general dyntype="filterexact" dynprm="0.02" gaintype="fixed" gainprm="0.85"
                 biastype="none" ctrlrange="0 2"/>
      </default>
      <site group="4" size="0.003" rgba="1 0.3 0.2 1"/>
    </default>
  </default>

  <worldbody>
    <body name="vehicle" pos="0 0 0.5" childclass="cf134">
      <freejoint name="root"/>
      <!-- 134 g (paper, section V). Inertia estimated from a component budget (cf134.md):
           battery 60 g, motors 4 x 11 g at the hubs, propellers 4 x 1.5 g, frame and
           electronics 24 g. -->
      <inertial pos="0 0 0" mass="0.134" diaginertia="1.93e-4 2.11e-4 4.00e-4"/>
      <geom name="body" class="frame" size="0.035 0.0175 0.012"/>
      <geom name="arm_fr_bl" class="arm" fromto="0.0575 -0.0575 0.008 -0.0575 0.0575 0.008"/>
      <geom name="arm_fl_br" class="arm" fromto="0.0575 0.0575 0.008 -0.0575 -0.0575 0.008"/>
      <!-- rotor hubs on the corners of the 11.5 cm x 11.5 cm footprint, rotor plane 2 cm above the
           centre of mass (assumption: the paper gives the footprint, not hub positions) -->
      <geom name="rotor_disk1" class="rotor_disk" pos="0.0575 -0.0575 0.02"/>
      <geom name="rotor_disk2" class="rotor_disk" pos="-0.0575 -0.0575 0.02"/>
      <geom name="rotor_disk3" class="rotor_disk" pos="-0.0575 0.0575 0.02"/>
      <geom name="rotor_disk4" class="rotor_disk" pos="0.0575 0.0575 0.02"/>
      <site name="rotor1" pos="0.0575 -0.0575 0.02"/>
      <site name="rotor2" pos="-0.0575 -0.0575 0.02"/>
      <site name="rotor3" pos="-0.0575 0.0575 0.02"/>
      <site name="rotor4" pos="0.0575 0.0575 0.02"/>
      <!-- IMU at the centre of mass, axes aligned with the body -->
      <site name="imu" pos="0 0 0"/>
      <camera name="chase" mode="trackcom" pos="-0.35 -0.35 0.08" xyaxes="0.707 -0.707 0.000 0.113 0.113 0.987"/>
    </body>
  </worldbody>

  <actuator>
    <general name="motor1" class="rotor" site="rotor1" gear="0 0 1 0 0 -0.006"/>
    <general name="motor2" class="rotor" site="rotor2" gear="0 0 1 0 0 0.006"/>
    <general name="motor3" class="rotor" site="rotor3" gear="0 0 1 0 0 -0.006"/>
    <general name="motor4" class="rotor" site="rotor4" gear="0 0 1 0 0 0.006"/>
  </actuator>
</mujoco>
