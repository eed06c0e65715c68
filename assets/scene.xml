<mujoco model="usv scene">
  <!-- The vessel on calm water, with light and a camera looking down. Physics options (time
       step, integrator, no gravity) come with the vessel, in usv.xml. -->
  <include file="usv.xml"/>

  <statistic center="0 0 0" extent="10"/>

  <visual>
    <headlight diffuse="0.6 0.6 0.6" ambient="0.3 0.3 0.3" specular="0 0 0"/>
    <global azimuth="90" elevation="-90" offwidth="640" offheight="640"/>
  </visual>

  <asset>
    <texture name="water" type="2d" builtin="checker" rgb1="0.12 0.35 0.55" rgb2="0.14 0.4 0.6"
      width="300" height="300"/>
    <material name="water" texture="water" texrepeat="10 10" reflectance="0.1"/>
  </asset>

  <worldbody>
    <light name="sun" pos="0 0 20" dir="0 0 -1" directional="true"/>
    <geom name="water" type="plane" size="20 20 0.1" pos="0 0 -0.05" material="water"
      contype="0" conaffinity="0"/>
    <camera name="top" pos="0 0 24" xyaxes="1 0 0 0 1 0" fovy="50"/>
  </worldbody>

  <keyframe>
    <key name="home" qpos="0 0 0" act="0 0"/>
  </keyframe>
</mujoco>
