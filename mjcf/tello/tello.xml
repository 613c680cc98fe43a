<mujoco model="tello">
  <!-- DJI Tello (RYZE Tech). Envelope 98 x 92.5 x 41 mm and 80 g from DJI's specification sheet;
       the inner layout (arm, motor and rotor sizes) is an approximation that fits that envelope.
       Frame: x forward, y left, z up; origin at the centre of the collision box. -->
  <compiler angle="radian"/>

  <default>
    <default class="tello">
      <default class="visual">
        <geom group="2" contype="0" conaffinity="0" density="0"/>
      </default>
      <default class="collision">
        <geom group="3" type="box" rgba="0.8 0.2 0.2 0.3"/>
      </default>
    </default>
  </default>

  <asset>
    <material name="shell" rgba="0.92 0.92 0.92 1"/>
    <material name="dark" rgba="0.15 0.15 0.15 1"/>
    <material name="lens" rgba="0.05 0.05 0.08 1"/>
    <material name="prop" rgba="0.75 0.75 0.75 0.6"/>
  </asset>

  <worldbody>
    <body name="tello" mocap="true" childclass="tello">
      <geom name="tello_box" class="collision" size="0.049 0.04625 0.0205" mass="0.080"/>
      <geom name="shell" class="visual" type="box" size="0.024 0.020 0.0125" pos="0 0 0.002"
        material="shell"/>
      <geom name="battery" class="visual" type="box" size="0.020 0.016 0.004" pos="-0.004 0 0.016"
        material="dark"/>
      <body name="camera" pos="0.024 0 0.003">
        <geom name="lens" class="visual" type="cylinder" size="0.004 0.0015" zaxis="1 0 0"
          material="lens"/>
        <camera name="fpv" pos="0.002 0 0" xyaxes="0 -1 0 0.1736482 0 0.9848078" fovy="131.8738"/>
      </body>
      <body name="sensor" pos="0 0 -0.0105">
        <geom name="tof_window" class="visual" type="box" size="0.006 0.004 0.0005" material="lens"/>
        <site name="imu" group="4"/>
      </body>
      <body name="arm_fl_br" euler="0 0 0.7378">
        <geom name="arm_fl_br" class="visual" type="box" size="0.038 0.003 0.002" material="shell"/>
        <body name="motor_fl" pos="0.0413 0 0">
          <geom name="motor_fl" class="visual" type="cylinder" size="0.006 0.007" material="dark"/>
          <body name="rotor_fl" pos="0 0 0.0085">
            <geom name="rotor_fl" class="visual" type="cylinder" size="0.0184 0.0008" material="prop"/>
          </body>
        </body>
        <body name="motor_br" pos="-0.0413 0 0">
          <geom name="motor_br" class="visual" type="cylinder" size="0.006 0.007" material="dark"/>
          <body name="rotor_br" pos="0 0 0.0085">
            <geom name="rotor_br" class="visual" type="cylinder" size="0.0184 0.0008" material="prop"/>
          </body>
        </body>
      </body>
      <body name="arm_fr_bl" euler="0 0 -0.7378">
        <geom name="arm_fr_bl" class="visual" type="box" size="0.038 0.003 0.002" material="shell"/>
        <body name="motor_fr" pos="0.0413 0 0">
          <geom name="motor_fr" class="visual" type="cylinder" size="0.006 0.007" material="dark"/>
          <body name="rotor_fr" pos="0 0 0.0085">
            <geom name="rotor_fr" class="visual" type="cylinder" size="0.0184 0.0008" material="prop"/>
          </body>
        </body>
        <body name="motor_bl" pos="-0.0413 0 0">
          <geom name="motor_bl" class="visual" type="cylinder" size="0.006 0.007" material="dark"/>
          <body name="rotor_bl" pos="0 0 0.0085">
            <geom name="rotor_bl" class="visual" type="cylinder" size="0.0184 0.0008" material="prop"/>
          </body>
        </body>
      </body>
    </body>
  </worldbody>

  <sensor>
    <framepos name="position" objtype="site" objname="imu"/>
    <framequat name="orientation" objtype="site" objname="imu"/>
  </sensor>
</mujoco>
