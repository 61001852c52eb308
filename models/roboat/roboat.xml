<!--
  Roboat, 1:4 scale: planar (3-DOF) hull with four fixed thrusters.
  MuJoCo world is NWU (X north, Y west, Z up); the body frame is FLU (X forward, Y port, Z up).
  Parameters are derived in README.md; their one source of truth is params.yaml, and the
  plant builder (testbed/vessel_model.py) writes the params.yaml values into this model when
  it composes a scene. tests/test_models.py checks that the numbers below equal params.yaml.
-->
<mujoco model="roboat">
  <compiler angle="radian" autolimits="true"/>

  <size nuserdata="60"/>

  <default>
    <default class="roboat">
      <default class="thruster">
        <site type="cylinder" size="0.03 0.04" rgba="0.15 0.15 0.15 1" group="2"/>
        <motor ctrlrange="-20 20"/>
      </default>
      <default class="hull_collision">
        <geom type="box" group="3" rgba="0.9 0.5 0.1 0.3" contype="1" conaffinity="1" condim="3"
              friction="0.3 0.005 0.0001" solref="0.04 1" solimp="0.95 0.99 0.002 0.5 2" margin="0.02"/>
      </default>
      <default class="hull_visual">
        <geom type="box" group="1" contype="0" conaffinity="0" mass="0" rgba="0.95 0.95 0.92 1"/>
      </default>
    </default>
  </default>

  <worldbody>
    <body name="hull" childclass="roboat">
      <!-- planar DOFs; armature holds the isotropic added mass (kg, kg m^2), README eq. (A3) -->
      <!-- the 6-DOF option (README "6-DOF option") inserts heave_z after sway_y and pitch, roll
           after yaw when the plant composes the scene; this file stays planar -->
      <joint name="surge_x" type="slide" axis="1 0 0" armature="0.982"/>
      <joint name="sway_y" type="slide" axis="0 1 0" armature="0.982"/>
      <joint name="yaw" type="hinge" axis="0 0 1" armature="0.2605"/>
      <!-- rigid mass 12 kg; Izz = m (L^2 + B^2) / 12 of a 0.90 x 0.45 m box (README) -->
      <inertial pos="0 0 0" mass="12" diaginertia="0.225 0.8325 1.0125"/>
      <!-- hull: waterline at z = 0, draft 0.035 m, depth 0.15 m -->
      <geom name="hull_collision" class="hull_collision" size="0.45 0.225 0.075" pos="0 0 0.04"/>
      <geom name="hull_deck" class="hull_visual" size="0.45 0.225 0.075" pos="0 0 0.04"/>
      <geom name="hull_bow_mark" class="hull_visual" type="sphere" size="0.04" pos="0.378 0 0.115"
            rgba="0.85 0.1 0.1 1"/>
      <site name="imu" pos="0 0 0.12" size="0.01" group="4"/>
      <!-- thrusters, eq. (32): u1 port (NED y=-a/2), u2 starboard, u3 bow, u4 stern -->
      <site name="thruster_1" class="thruster" pos="-0.3 0.45 -0.0175" zaxis="1 0 0"/>
      <site name="thruster_2" class="thruster" pos="-0.3 -0.45 -0.0175" zaxis="1 0 0"/>
      <site name="thruster_3" class="thruster" pos="0.225 0 -0.0175" zaxis="0 1 0"/>
      <site name="thruster_4" class="thruster" pos="-0.225 0 -0.0175" zaxis="0 1 0"/>
    </body>
  </worldbody>

  <tendon>
    <!-- sway excess added mass m22 - m11 along the sway axis; coefficients re-aimed every
         force evaluation by testbed/hydrodynamics.py (README eq. (A4)) -->
    <fixed name="sway_added_mass" armature="10.336">
      <joint joint="surge_x" coef="0"/>
      <joint joint="sway_y" coef="1"/>
    </fixed>
  </tendon>

  <actuator>
    <!-- gear in the site frame: surge thrusters push along body +X (forward), sway thrusters
         along body -Y (starboard, NED +y), so a positive u is a positive NED force -->
    <motor name="u1" class="thruster" site="thruster_1" gear="0 0 1 0 0 0"/>
    <motor name="u2" class="thruster" site="thruster_2" gear="0 0 1 0 0 0"/>
    <motor name="u3" class="thruster" site="thruster_3" gear="0 0 -1 0 0 0"/>
    <motor name="u4" class="thruster" site="thruster_4" gear="0 0 -1 0 0 0"/>
  </actuator>

  <keyframe>
    <key name="rest" qpos="0 0 0"/>
  </keyframe>
</mujoco>
