<mujoco model="usv arena">
  <!-- The path-planning arena: the vessel scene plus the goal region and three moving
       obstacles. Obstacles and goal are mocap bodies placed by the task. Each obstacle is drawn
       as a cylinder and collides as a sphere of the same radius at the waterline (a circle in
       the plane, collided in closed form), with the hull (conaffinity 1 meets the hull's
       contype 1) but not with other obstacles. -->
  <include file="scene.xml"/>

  <default>
    <default class="obstacle">
      <geom type="cylinder" size="0.5 0.15" contype="0" conaffinity="0" material="obstacle"/>
      <default class="obstacle_collision">
        <geom type="sphere" size="0.5" contype="2" conaffinity="1" group="3"/>
      </default>
    </default>
  </default>

  <asset>
    <material name="obstacle" rgba="0.8 0.15 0.15 1"/>
    <material name="goal" rgba="0.2 0.8 0.3 0.6"/>
  </asset>

  <worldbody>
    <body name="goal" mocap="true" pos="0 8 0">
      <geom name="goal" type="box" size="2.5 0.5 0.01" material="goal" contype="0" conaffinity="0"/>
    </body>
    <body name="obstacle_0" mocap="true" pos="0 6 0">
      <geom name="obstacle_0" class="obstacle"/>
      <geom name="obstacle_0_collision" class="obstacle_collision"/>
    </body>
    <body name="obstacle_1" mocap="true" pos="5 5 0">
      <geom name="obstacle_1" class="obstacle"/>
      <geom name="obstacle_1_collision" class="obstacle_collision"/>
    </body>
    <body name="obstacle_2" mocap="true" pos="-5 5 0">
      <geom name="obstacle_2" class="obstacle"/>
      <geom name="obstacle_2_collision" class="obstacle_collision"/>
    </body>
  </worldbody>

  <!-- How many contacts the hull has (0: none), read after every step: a per-arena contact
       flag that needs no scan of MuJoCo's contact list, the same alone and in a batch. -->
  <sensor>
    <contact name="hull_contact" geom1="usv_collision" data="found" num="1"/>
  </sensor>
</mujoco>
