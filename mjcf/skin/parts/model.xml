<!--
  Skin sample (thesis §3.4, Fig. 73-77): the settings every generated case shares.

  The ribs, the FMC flex, the stringers and the grips depend on the skin, the strain and the
  mesh, so pammorph_mj.models.skin_sample.build_spec() loads this file and adds them through
  MjSpec (see README.md). On its own the file compiles to an empty world.

  Integrator: Euler, the step chosen from the assembled stiffness (README "Stable step"); the
  flex elasticity MuJoCo would add needs discrete or Euler anyway.
  Gravity off: the load is the applied pressure (lead shot over sand in the thesis).
-->
<mujoco model="skin sample">
  <compiler angle="radian"/>
  <option integrator="Euler" gravity="0 0 0"/>
</mujoco>
