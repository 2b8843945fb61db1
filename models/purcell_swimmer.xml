<mujoco model="purcell_swimmer">
  <compiler angle="radian" meshdir="assets"/>

  <default>
    <default class="purcell">
      <geom contype="0" conaffinity="0" rgba="0.9 0.9 0.85 1"/>
      <default class="link">
        <geom type="box" fluidshape="ellipsoid" density="1240"/>
      </default>
      <default class="lateral_joint">
        <joint range="-1.5708 1.5708" limited="true"/>
      </default>
      <default class="visual">
        <geom group="2"/>
      </default>
      <default class="wetted">
        <geom group="3" rgba="0.3 0.6 1 0.3"/>
      </default>
    </default>
  </default>

  <asset>
    <mesh name="float" content_type="model/obj" file="float.obj"/>
    <mesh name="housing" content_type="model/obj" file="housing.obj"/>
  </asset>

  <worldbody>
    <body name="central_link" childclass="purcell" simple="false">
      <joint name="root_x" type="slide" axis="1 0 0"/>
      <joint name="root_y" type="slide" axis="0 1 0"/>
      <joint name="root_yaw"/>
      <geom name="central_link" class="link" size="0.02025 0.015 0.01"/>
      <geom name="rear_motor" size="0.005 0.006 0.013" pos="-0.01525 0 0" type="box" rgba="0.6 0.6 0.65 1" mass="0.0095"/>
      <geom name="front_motor" size="0.005 0.006 0.013" pos="0.01525 0 0" type="box" rgba="0.6 0.6 0.65 1" mass="0.0095"/>
      <site name="central_centre" size="0.003"/>
      <body name="float" simple="false">
        <inertial pos="0.0017029 0.00113527 0.0555582" quat="-0.00614315 0.705007 -0.00349067 0.709165" mass="0.132127" diaginertia="0.000142507 0.000121228 6.83403e-05"/>
        <geom name="float" class="visual" quat="1 0 0 0" type="mesh" rgba="1 0.55 0.1 1" mesh="float"/>
        <geom name="housing" class="visual" pos="0 0 -4.57967e-16" quat="1 0 0 0" type="mesh" rgba="0.2 0.3 0.4 1" mesh="housing"/>
        <geom name="float_wetted" class="wetted" size="0.06 0.04 0.011" pos="0 0 0.021" type="ellipsoid" fluidshape="ellipsoid"/>
        <site name="marker_0" size="0.004" pos="0.036 0.024 0.075" rgba="1 1 1 1"/>
        <site name="marker_1" size="0.004" pos="-0.036 0.024 0.075" rgba="1 1 1 1"/>
        <site name="marker_2" size="0.004" pos="-0.036 -0.024 0.075" rgba="1 1 1 1"/>
        <site name="marker_3" size="0.004" pos="0.036 -0.012 0.075" rgba="1 1 1 1"/>
        <site name="mocap" size="0.002" pos="0 0 0.075"/>
      </body>
      <body name="front_link" pos="0.02025 0 0" simple="false">
        <joint name="front_joint" class="lateral_joint"/>
        <geom name="front_link" class="link" size="0.07382 0.0025 0.01" pos="0.07382 0 0"/>
        <site name="front_centre" size="0.003" pos="0.07382 0 0"/>
      </body>
      <body name="rear_link" pos="-0.02025 0 0" quat="0 0 0 1" simple="false">
        <joint name="rear_joint" class="lateral_joint" axis="0 0 -1"/>
        <geom name="rear_link" class="link" size="0.07382 0.0025 0.01" pos="0.07382 0 0"/>
        <site name="rear_centre" size="0.003" pos="0.07382 0 0"/>
      </body>
    </body>
  </worldbody>

  <actuator>
    <general name="front_joint" joint="front_joint" ctrlrange="-6 6" ctrllimited="true" actlimited="false" gear="100.37" armature="1e-09" dyntype="dcmotor" dynprm="0" actearly="true" gaintype="dcmotor" biastype="dcmotor" gainprm="36.44 0.00452285"/>
    <general name="rear_joint" joint="rear_joint" ctrlrange="-6 6" ctrllimited="true" actlimited="false" gear="100.37" armature="1e-09" dyntype="dcmotor" dynprm="0" actearly="true" gaintype="dcmotor" biastype="dcmotor" gainprm="36.44 0.00425939"/>
  </actuator>

  <sensor>
    <jointpos joint="front_joint" name="front_encoder"/>
    <jointpos joint="rear_joint" name="rear_encoder"/>
    <framepos objtype="site" objname="mocap" name="float_pos"/>
    <framequat objtype="site" objname="mocap" name="float_quat"/>
  </sensor>
</mujoco>
