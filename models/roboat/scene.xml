<mujoco model="roboat_scene">
  <!-- One Roboat in open water with a short quay, for viewing this folder on its own
       (python -m mujoco.viewer --mjcf models/roboat/scene.xml). Without the testbed's
       passive callback it has the rigid body and added mass but no hydrodynamic damping. -->
  <include file="roboat.xml"/>

  <option timestep="0.004" integrator="RK4"/>

  <visual>
    <headlight ambient="0.35 0.35 0.35" diffuse="0.6 0.6 0.6"/>
  </visual>

  <asset>
    <texture name="water_tex" type="2d" builtin="gradient" rgb1="0.16 0.33 0.45" rgb2="0.10 0.24 0.36"
             width="256" height="256"/>
    <material name="water_mat" texture="water_tex" reflectance="0.05"/>
    <material name="quay_mat" rgba="0.55 0.45 0.38 1"/>
  </asset>

  <worldbody>
    <light name="sun" pos="0 0 20" dir="0.2 0.1 -1" directional="true" castshadow="false"/>
    <geom name="water_surface" type="plane" size="20 20 1" material="water_mat" contype="0" conaffinity="0"/>
    <geom name="quay" type="box" size="0.5 10 1" pos="6 0 0" material="quay_mat" solref="0.04 1"
          solimp="0.95 0.99 0.002 0.5 2"/>
  </worldbody>
</mujoco>
