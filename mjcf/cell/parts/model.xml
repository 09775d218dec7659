<!--
  The morphing cell (thesis §3.4.3, Fig. 78): the x-frame of mjcf/xframe/ with the cell skin
  stretched between the wing-side root fixture and the wingtip cap.

  This file holds only what the cell adds; pammorph_mj.models.cell.build_spec() loads scene.xml
  (which includes it), attaches the x-frame's model.xml spec (pammorph_mj.models.xframe.build_spec,
  prefix "xf_") to the frame "xframe_mount" through MjSpec.attach, removes the x-frame's MTS crosshead servo (the skin, not a test machine, loads
  the cap), and adds the skin tendon from site "skin_root_edge" to a site on the cap, with its
  stiffness, rest length and damping from pammorph_mj/data/cell.toml and the skin budget.

  Frame: as the x-frame's: x chordwise, y spanwise (outboard +y), z normal to the wing.
  The skin's active region runs from the root bond edge (site skin_root_edge, on the fixture)
  to the cap's bond edge; build_spec places the root edge so that the active region is
  9.1 cm long at rest (the x-frame's pin-to-pin L_y0 is 3.5 in = 8.89 cm).
-->
<mujoco model="morphing cell">
  <compiler autolimits="true"/>
  <option timestep="0.0005" integrator="discrete"/>

  <default>
    <default class="cell_visual">
      <geom type="box" contype="0" conaffinity="0" group="2"/>
    </default>
    <default class="skin">
      <tendon width="0.003" rgba="0.2 0.8 0.3 1"/>
    </default>
  </default>

  <worldbody>
    <!-- Root fixture: carries the inboard 25.4 mm bonded end of the skin. -->
    <geom name="root_fixture" class="cell_visual" pos="0 -0.0148 -0.01" size="0.1715 0.0127 0.003"
          rgba="0.35 0.35 0.4 1" mass="0"/>
    <site name="skin_root_edge" pos="0 -0.0021 0" size="0.002" group="3"/>
    <frame name="xframe_mount"/>
  </worldbody>
</mujoco>
