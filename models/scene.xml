<mujoco model="purcell_scene">
  <include file="purcell_swimmer.xml"/>
  <compiler angle="radian"/>

  <option timestep="0.0025" gravity="0 0 0" integrator="implicitfast"/>

  <worldbody>
    <geom name="pool_floor" size="2 2 0.05" pos="0 0 -0.3" type="plane" contype="0" conaffinity="0" rgba="0.55 0.75 0.85 1"/>
    <camera name="top" pos="0 0 1.6"/>
    <light name="sun" pos="0 0 2" type="directional"/>
  </worldbody>
</mujoco>
