<!--
  Single PAM Test Apparatus (SPTA), thesis §2.2, Fig. 8 and 12, Eq. 3.

  z up, metres, kilograms. One degree of freedom: the spring plate slides vertically on its
  guide rod (joint plate_slide, qpos = x, positive up = PAM contraction, 0 where the PAM has
  its rest active length L0). The PAM is the spatial tendon "pam" between the bottom of the
  top fitting (site pam_top, on the fixed beam) and the top of the bottom fitting (site
  pam_bottom, on the plate): its length is the PAM's active length.

  Values marked "pushed" are placeholders overwritten by pammorph_mj.models.spta through MjSpec from
  pammorph_mj/data/spta.toml and the PAM data file: the plate height (so that the tendon
  length at qpos = 0 is L0), the moving mass, the damping, the actuator ranges, the timestep,
  gravity and the home keyframe. See README.md for where every number comes from.

  Forces (sign convention): both actuators are motors with gear -1, so ctrl is a pull in
  newtons, >= 0, and the actuatorfrc sensors read that pull. "pam_pull" acts along the PAM tendon (shortens it, lifts the plate);
  "spring_pull" acts on the slide joint (pulls the plate down) and carries the total tension
  of the four springs, a nonlinear function of x computed in Python each step
  (pammorph_mj.physics.spring.spring_force). The PAM pressure is a Python state (no sensor here).
-->
<mujoco model="spta">
  <compiler angle="degree" autolimits="true"/>
  <option timestep="1e-4" gravity="0 0 -9.81" integrator="Euler">  <!-- pushed -->
    <flag contact="disable"/>
  </option>

  <default>
    <default class="spta">
      <geom contype="0" conaffinity="0" density="0" group="1"/>
      <site group="3" size="0.003"/>
      <tendon width="0.0015" rgba="0.75 0.75 0.8 1"/>
    </default>
  </default>

  <asset>
    <material name="aluminium" rgba="0.78 0.80 0.83 1"/>
    <material name="extrusion" rgba="0.55 0.57 0.60 1"/>
    <material name="steel" rgba="0.45 0.47 0.50 1"/>
    <material name="load_cell" rgba="0.20 0.35 0.65 1"/>
    <material name="brass" rgba="0.80 0.65 0.30 1"/>
    <material name="kevlar" rgba="0.90 0.75 0.20 1"/>
  </asset>

  <worldbody>
    <!-- fixed frame: 80/20 base and post, cantilevered C-channel beam (Fig. 8a) -->
    <body name="frame" childclass="spta">
      <geom name="base" type="box" pos="-0.04 0 0.00635" size="0.16 0.12 0.00635" material="extrusion"/>
      <geom name="post" type="box" pos="-0.16 0 0.2127" size="0.01905 0.01905 0.2" material="extrusion"/>
      <geom name="beam_web" type="box" pos="-0.07 0 0.4095" size="0.10 0.0254 0.0032" material="aluminium"/>
      <geom name="beam_flange_front" type="box" pos="-0.07 0.0222 0.3936" size="0.10 0.0032 0.0159" material="aluminium"/>
      <geom name="beam_flange_back" type="box" pos="-0.07 -0.0222 0.3936" size="0.10 0.0032 0.0159" material="aluminium"/>
      <!-- threaded air-through rod and pressure-transducer block above the PAM -->
      <geom name="top_fitting" type="cylinder" pos="0 0 0.3913" size="0.0079 0.015" material="brass"/>
      <geom name="pressure_block" type="box" pos="0.022 0 0.3913" size="0.0127 0.0127 0.0127" material="aluminium"/>
      <site name="pam_top" pos="0 0 0.3763"/>
      <!-- LVDT body hanging from the beam beside the plate -->
      <geom name="lvdt_body" type="cylinder" pos="0.065 0 0.30" size="0.0095 0.06" material="steel"/>
      <geom name="lvdt_bracket" type="box" pos="0.05 0 0.3765" size="0.03 0.01 0.0032" material="aluminium"/>
      <!-- guide tube between the springs, lined with sleeve bearings -->
      <geom name="guide_tube" type="cylinder" pos="0 0 0.0527" size="0.0095 0.04" material="aluminium"/>
      <!-- eye hooks of the four springs on the base -->
      <site name="base_hook_1" pos="0.035 0.035 0.0227"/>
      <site name="base_hook_2" pos="-0.035 0.035 0.0227"/>
      <site name="base_hook_3" pos="-0.035 -0.035 0.0227"/>
      <site name="base_hook_4" pos="0.035 -0.035 0.0227"/>
    </body>

    <!-- moving parts: spring plate, eye hooks, load cell, bottom PAM fitting, guide rod,
         LVDT core bolt (Eq. 3's M). Geoms are massless (class density 0); the mass is the
         explicit inertial, pushed from spta.toml. -->
    <body name="plate" pos="0 0 0.1661" childclass="spta">  <!-- pos pushed -->
      <joint name="plate_slide" type="slide" axis="0 0 1" damping="30"/>  <!-- damping pushed -->
      <inertial pos="0 0 0" mass="0.4" diaginertia="4e-4 4e-4 6e-4"/>  <!-- pushed -->
      <geom name="plate" type="box" size="0.05 0.05 0.003175" material="aluminium"/>
      <geom name="load_cell" type="cylinder" pos="0 0 0.0232" size="0.0127 0.02" material="load_cell"/>
      <geom name="bottom_fitting" type="cylinder" pos="0 0 0.0507" size="0.0079 0.0075" material="brass"/>
      <site name="pam_bottom" pos="0 0 0.0582"/>
      <geom name="guide_rod" type="cylinder" pos="0 0 -0.053" size="0.00476 0.05" material="steel"/>
      <geom name="lvdt_core" type="cylinder" pos="0.065 0 0.15" size="0.003 0.04" material="steel"/>
      <geom name="lvdt_arm" type="box" pos="0.0575 0 0.0" size="0.0075 0.004 0.003175" material="aluminium"/>
      <geom name="lvdt_rod" type="cylinder" pos="0.065 0 0.055" size="0.0015 0.055" material="steel"/>
      <site name="plate_hook_1" pos="0.035 0.035 -0.0132"/>
      <site name="plate_hook_2" pos="-0.035 0.035 -0.0132"/>
      <site name="plate_hook_3" pos="-0.035 -0.035 -0.0132"/>
      <site name="plate_hook_4" pos="0.035 -0.035 -0.0132"/>
    </body>
  </worldbody>

  <tendon>
    <!-- the PAM's active length; width is drawing only (pushed: braid radius at rest) -->
    <spatial name="pam" class="spta" width="0.00775" rgba="0.90 0.75 0.20 1">
      <site site="pam_top"/>
      <site site="pam_bottom"/>
    </spatial>
    <!-- the four tension springs, drawing and length only: their force is spring_pull -->
    <spatial name="spring_1" class="spta"><site site="plate_hook_1"/><site site="base_hook_1"/></spatial>
    <spatial name="spring_2" class="spta"><site site="plate_hook_2"/><site site="base_hook_2"/></spatial>
    <spatial name="spring_3" class="spta"><site site="plate_hook_3"/><site site="base_hook_3"/></spatial>
    <spatial name="spring_4" class="spta"><site site="plate_hook_4"/><site site="base_hook_4"/></spatial>
  </tendon>

  <actuator>
    <!-- ctrl = PAM pull in N (>= 0); gear -1 turns a positive tendon force into tension -->
    <motor name="pam_pull" tendon="pam" gear="-1" ctrlrange="0 2000"/>  <!-- range pushed -->
    <!-- ctrl = total pull of the four springs in N (>= 0), downward on the plate -->
    <motor name="spring_pull" joint="plate_slide" gear="-1" ctrlrange="0 5000"/>  <!-- range pushed -->
  </actuator>

  <sensor>
    <jointpos name="plate_position" joint="plate_slide"/>
    <jointvel name="plate_velocity" joint="plate_slide"/>
    <tendonpos name="pam_length" tendon="pam"/>
    <tendonvel name="pam_length_rate" tendon="pam"/>
    <actuatorfrc name="pam_force" actuator="pam_pull"/>
    <actuatorfrc name="spring_force" actuator="spring_pull"/>
    <accelerometer name="plate_accelerometer" site="pam_bottom"/>
  </sensor>

  <keyframe>
    <!-- static equilibrium at atmospheric PAM pressure with the springs' pre-tension; pushed -->
    <key name="home" qpos="0" qvel="0" ctrl="0 0"/>
  </keyframe>
</mujoco>
