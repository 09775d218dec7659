<!--
  An antagonistic pair of McKibben muscles on a hinge, in plain MJCF with the pammorph.pam plugin
  (native/README.md lists its attributes). Nothing but the plugin library is needed to load it:
  `import pammorph_mj`, or mujoco.mj_loadPluginLibrary("<site-packages>/pammorph_mj/_native/libpammorph_mj_plugins.so").

  The arm turns about the vertical hinge "elbow" (gravity exerts no torque on it). Each muscle is a
  spatial tendon from an anchor on the base to a lever site 2 cm beside the hinge axis, 0.25 m long
  at qpos0: the flexor (+y side) shortens when the arm turns positive, the extensor the other way.
  Each muscle is its own pneumatic line (one plugin instance: supply, 5/3 valve port 2, 0.3 m
  tube, chamber); ctrl is its valve signal in volts (0 fills, 4.8 holds with the deadband leak,
  10 exhausts) and dynprm[0] its supply pressure, absolute Pa (90 psig here).

  actdim="7": pressure and gas mass, the 5 ms spool lag, the tube delay line (0.3 m at the
  speed of sound is 1.75 steps of 0.5 ms: 2 slots) and the fv13 tube-loss warm starts. A wrong actdim fails
  compilation naming the right one.

  Tables (<custom><text>, the CSV formats of native/README.md):
  * arm.pam_force, arm.pam_volume: the ideal McKibben muscle (Chou and Hannaford 1996) with
    D0 = 12.7 mm, braid angle 25 deg, L0 = 0.25 m:
      F = (pi D0^2 / 4) P_gauge (3 (1 - eps)^2 / tan^2(25 deg) - 1 / sin^2(25 deg)), >= 0
      V = L0 (1 - eps) (pi D0^2 / 4) (1 - (1 - eps)^2 cos^2(25 deg)) / sin^2(25 deg)
    on 0-120 psig x eps -0.05..0.35 (6 significant digits; tests/test_pam_arm.py checks them).
  * arm.valve_areas: an illustrative proportional 5/3 valve, 3.9e-5 m^2 open, 3.9e-7 m^2 leak in
    the 4.3-5.3 V deadband, linear in between.
  The joint range (+-0.6 rad) keeps both contractions inside the table (|eps| <= 0.048).
-->
<mujoco model="pam_arm">
  <compiler autolimits="true" angle="radian"/>
  <option timestep="0.0005"/>

  <extension>
    <plugin plugin="pammorph.pam">
      <instance name="flexor">
        <config key="valve_areas" value="arm.valve_areas"/>
        <config key="pam_force" value="arm.pam_force"/>
        <config key="pam_volume" value="arm.pam_volume"/>
        <config key="tube_length" value="0.3"/>
        <config key="spool_tau" value="0.005"/>
        <config key="rest_length" value="0.25"/>
        <config key="active_length" value="0.25"/>
      </instance>
      <instance name="extensor">
        <config key="valve_areas" value="arm.valve_areas"/>
        <config key="pam_force" value="arm.pam_force"/>
        <config key="pam_volume" value="arm.pam_volume"/>
        <config key="tube_length" value="0.3"/>
        <config key="spool_tau" value="0.005"/>
        <config key="rest_length" value="0.25"/>
        <config key="active_length" value="0.25"/>
      </instance>
    </plugin>
  </extension>

  <custom>
    <text name="arm.valve_areas"><![CDATA[
      voltage_v,in2_m2,ex2_m2,in4_m2,ex4_m2
      0,3.9e-05,0,0,3.9e-05
      4.3,3.9e-07,3.9e-07,3.9e-07,3.9e-07
      5.3,3.9e-07,3.9e-07,3.9e-07,3.9e-07
      10,0,3.9e-05,3.9e-05,0
    ]]></text>
    <text name="arm.pam_force"><![CDATA[
      p_gauge_psi,-0.05,0,0.05,0.1,0.15,0.2,0.25,0.3,0.35
      0,0,0,0,0,0,0,0,0,0
      20,167.903,143.201,119.703,97.41,76.3222,56.4395,37.7617,20.289,4.02131
      40,335.807,286.401,239.406,194.82,152.644,112.879,75.5235,40.578,8.04262
      60,503.71,429.602,359.108,292.23,228.967,169.318,113.285,60.867,12.0639
      80,671.613,572.802,478.811,389.64,305.289,225.758,151.047,81.156,16.0852
      100,839.517,716.003,598.514,487.05,381.611,282.197,188.809,101.445,20.1065
      120,1007.42,859.203,718.217,584.46,457.933,338.637,226.57,121.734,24.1279
    ]]></text>
    <text name="arm.pam_volume"><![CDATA[
      p_gauge_psi,-0.05,0,0.05,0.1,0.15,0.2,0.25,0.3,0.35
      0,1.75778e-05,3.16692e-05,4.3576e-05,5.34074e-05,6.12726e-05,6.72808e-05,7.15413e-05,7.41633e-05,7.52561e-05
      20,1.75778e-05,3.16692e-05,4.3576e-05,5.34074e-05,6.12726e-05,6.72808e-05,7.15413e-05,7.41633e-05,7.52561e-05
      40,1.75778e-05,3.16692e-05,4.3576e-05,5.34074e-05,6.12726e-05,6.72808e-05,7.15413e-05,7.41633e-05,7.52561e-05
      60,1.75778e-05,3.16692e-05,4.3576e-05,5.34074e-05,6.12726e-05,6.72808e-05,7.15413e-05,7.41633e-05,7.52561e-05
      80,1.75778e-05,3.16692e-05,4.3576e-05,5.34074e-05,6.12726e-05,6.72808e-05,7.15413e-05,7.41633e-05,7.52561e-05
      100,1.75778e-05,3.16692e-05,4.3576e-05,5.34074e-05,6.12726e-05,6.72808e-05,7.15413e-05,7.41633e-05,7.52561e-05
      120,1.75778e-05,3.16692e-05,4.3576e-05,5.34074e-05,6.12726e-05,6.72808e-05,7.15413e-05,7.41633e-05,7.52561e-05
    ]]></text>
  </custom>

  <default>
    <default class="muscle">
      <tendon width="0.006" rgba="0.85 0.55 0.2 1"/>
    </default>
  </default>

  <worldbody>
    <geom name="base" type="box" pos="-0.25 0 -0.02" size="0.02 0.06 0.02" rgba="0.35 0.35 0.4 1"/>
    <site name="flexor_origin" pos="-0.25 0.02 0" size="0.004"/>
    <site name="extensor_origin" pos="-0.25 -0.02 0" size="0.004"/>
    <geom name="post" type="cylinder" pos="0 0 -0.03" size="0.008 0.03" rgba="0.35 0.35 0.4 1"/>
    <body name="forearm">
      <joint name="elbow" type="hinge" axis="0 0 1" range="-0.6 0.6" damping="0.05"/>
      <geom name="lever" type="box" size="0.006 0.03 0.006" mass="0.05" rgba="0.6 0.6 0.65 1"/>
      <geom name="forearm" type="capsule" fromto="0 0 0 0.3 0 0" size="0.012" mass="0.5" rgba="0.6 0.6 0.65 1"/>
      <site name="flexor_insertion" pos="0 0.02 0" size="0.004"/>
      <site name="extensor_insertion" pos="0 -0.02 0" size="0.004"/>
    </body>
  </worldbody>

  <tendon>
    <spatial name="flexor" class="muscle">
      <site site="flexor_origin"/>
      <site site="flexor_insertion"/>
    </spatial>
    <spatial name="extensor" class="muscle">
      <site site="extensor_origin"/>
      <site site="extensor_insertion"/>
    </spatial>
  </tendon>

  <actuator>
    <plugin name="flexor" plugin="pammorph.pam" instance="flexor" tendon="flexor" gear="-1" actdim="7"
            dynprm="721853.2" ctrlrange="0 10"/>
    <plugin name="extensor" plugin="pammorph.pam" instance="extensor" tendon="extensor" gear="-1" actdim="7"
            dynprm="721853.2" ctrlrange="0 10"/>
  </actuator>

  <keyframe>
    <key name="home" ctrl="4.8 4.8"/>
  </keyframe>
</mujoco>
