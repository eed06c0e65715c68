<mujoco model="usv">
  <!-- Unmanned surface vessel: a planar hull (surge/sway/yaw) driven by two stern thrusters.
       Frames: world x east, y north, z up; body x forward, y to port; the joints' origin is the
       hull's midship point (body origin). The rigid-body mass, CG offset and yaw inertia below
       are the "paper" preset's (the Otter Froude-scaled to a 1 m hull), as are the thrusters'
       propeller-speed range (rad/s) and lag; usv_mujoco.vessel.model rewrites them from
       VesselParams. The thruster actuators hold each propeller's lagged speed as activation and
       apply no force (gain 0): usv_mujoco.vessel.coupling applies the thrust k n|n| at the
       thruster sites' lever arm. Having no force, they need no site transmission (whose
       Jacobian costs O(nv) per actuator, quadratic in a batch model): joint usv_x stands in. -->
  <!-- The hydrodynamic coupling (usv_mujoco.vessel.coupling) writes the force that makes
       MuJoCo's semi-implicit Euler update land on its own midpoint step, so the vessel needs the
       Euler integrator; gravity is off because the hull moves in the horizontal plane only
       (3-DOF maneuvering, no hydrostatics). -->
  <!-- Contacts are solved from scratch at every step (no warm start) with sparse Jacobians,
       so that a vessel's contact response is the same bits alone and in a batch model of any
       size (a warm start is accepted or not by comparing costs over the whole model, and
       dense products round differently at other sizes). -->
  <option timestep="0.01" gravity="0 0 0" integrator="Euler" jacobian="sparse">
    <flag warmstart="disable"/>
  </option>
  <!-- userdata holds the coupling's history (valid flag, u, v, r of the last substep), so that
       it is part of MjData: copied with it, zeroed by mj_resetData. -->
  <size nuserdata="4"/>

  <default>
    <default class="usv">
      <joint damping="0" armature="0" limited="false"/>
      <site group="3" size="0.03"/>
      <default class="usv_visual">
        <geom type="mesh" contype="0" conaffinity="0" group="2" density="0" material="usv_hull"/>
      </default>
      <default class="usv_collision">
        <!-- A sphere at the waterline: in the plane it is the hull's collision circle, and
             MuJoCo collides spheres in closed form (exact, the same wherever the arena sits). -->
        <geom type="sphere" group="3" contype="1" conaffinity="2" density="0" rgba="1 0.5 0 0.25"/>
      </default>
      <default class="usv_thruster">
        <general dyntype="filterexact" gaintype="fixed" gainprm="0" biastype="none"
          gear="1 0 0 0 0 0" ctrllimited="true"/>
      </default>
    </default>
  </default>

  <asset>
    <material name="usv_hull" rgba="0.95 0.45 0.1 1"/>
    <material name="usv_deck" rgba="0.9 0.9 0.9 1"/>
    <mesh name="usv_hull" vertex="-0.5 0.25 -0.05  -0.5 -0.25 -0.05  0.2 0.25 -0.05  0.2 -0.25 -0.05
      0.5 0 -0.05  -0.5 0.25 0.12  -0.5 -0.25 0.12  0.2 0.25 0.12  0.2 -0.25 0.12  0.5 0 0.12"/>
  </asset>

  <worldbody>
    <body name="usv" childclass="usv">
      <inertial pos="0.0765625 0 0" mass="10" diaginertia="0.2359703 0.2359703 0.4719406"/>
      <joint name="usv_x" type="slide" axis="1 0 0"/>
      <joint name="usv_y" type="slide" axis="0 1 0"/>
      <joint name="usv_yaw" type="hinge" axis="0 0 1"/>
      <geom name="usv_hull" class="usv_visual" mesh="usv_hull"/>
      <geom name="usv_deck" class="usv_visual" type="box" size="0.12 0.1 0.04" pos="-0.15 0 0.16"
        material="usv_deck"/>
      <geom name="usv_collision" class="usv_collision" size="0.5"/>
      <site name="thruster_port" pos="-0.45 0.1975 0"/>
      <site name="thruster_starboard" pos="-0.45 -0.1975 0"/>
    </body>
  </worldbody>

  <actuator>
    <general name="thruster_port" class="usv_thruster" joint="usv_x" dynprm="0.0707107"
      ctrlrange="-143.8774 146.9804"/>
    <general name="thruster_starboard" class="usv_thruster" joint="usv_x" dynprm="0.0707107"
      ctrlrange="-143.8774 146.9804"/>
  </actuator>
</mujoco>
