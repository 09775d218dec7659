<!--
  X-frame span-extension linkage (thesis §1.3.3, Fig. 4-5): one scissor bay of two legs pinned
  at their midpoints, PAMs chordwise across the inboard and the outboard pair of pinned ends.

  Frame: x chordwise, y spanwise (outboard +y), z normal to the wing. The inboard rail lies on
  y = 0 and is fixed to the wing; the wingtip cap slides spanwise on x = 0.

  The numbers below are the nominal design (18 deg start, L_y 3.5 in, L_ap/(L/2) = 1) so that this
  file compiles and views on its own; pammorph_mj.models.xframe.build_spec() overwrites every
  dimension, mass and numerical setting from pammorph_mj/data/xframe.toml through MjSpec.

  Closed loops: the tree is world -> {root carriers, centre carrier -> legs, cap -> cap carriers};
  the four pinned leg ends are joined to their carriers by site-based connect constraints.
  In the plane the loops are over-constrained by one redundant row (both outboard ends must
  reach the same cap height), exactly as in the real scissor; MuJoCo's soft constraints handle
  the redundancy.

  Integrator: "discrete" (MuJoCo 4) solves the pins, the joint damping and the crosshead's kv in
  one implicit step. With implicitfast the damping update is split from the constraint solve and
  the crosshead force read during a moving sweep was off Eq. 1 by up to 29 % (1 s sweep), 7 % (4 s);
  with discrete 0.4 % and 0.05 %. Static holds agree either way.

  Joint damping and armature (class xframe, slide) are small numerical aids: they damp ringing of
  the light legs and pin carriers and keep the mass matrix well conditioned; at rest they exert
  nothing, so no quasi-static figure depends on them.

  Sign convention of the PAM motors: ctrl = PAM tension in newtons (>= 0, pull only). The motors
  have gear = -1, so the actuator length is minus the tendon length and a positive actuator force
  shortens the tendon: data.actuator_force[pam_*] is the PAM tension, positive.
  The crosshead is a position servo on the cap slide (the MTS stand-in of Fig. 6); its
  actuator_force is the force on the cap, positive outboard, so the linkage's output force is
  F_y = -actuator_force[crosshead] at rest.
-->
<mujoco model="xframe">
  <compiler autolimits="true"/>

  <option timestep="0.0005" integrator="discrete"/>

  <default>
    <default class="xframe">
      <joint damping="1e-4" armature="1e-6"/>
      <equality solref="0.001 1" solimp="0.9999 0.9999 0.001 0.5 2"/>
      <site size="0.002" rgba="0.9 0.2 0.2 1" group="3"/>
      <default class="slide">
        <joint type="slide" damping="0.05" armature="1e-3"/>
      </default>
      <default class="hinge">
        <joint type="hinge" axis="0 0 1"/>
      </default>
      <default class="visual">
        <geom type="box" contype="0" conaffinity="0" group="2"/>
      </default>
      <default class="pam">
        <tendon width="0.004" rgba="0.95 0.75 0.1 1"/>
        <general ctrlrange="0 3000"/>
      </default>
    </default>
  </default>

  <worldbody>
    <geom name="root_rail" class="visual" pos="0 -0.004 0" size="0.1715 0.003 0.003"
          rgba="0.4 0.4 0.45 1" mass="0"/>

    <body name="root_carrier_left" childclass="xframe" pos="-0.136803 0 0">
      <joint name="root_carrier_left_x" class="slide" axis="1 0 0"/>
      <geom name="root_carrier_left_block" class="visual" size="0.006 0.004 0.004" mass="0.005"
            rgba="0.3 0.3 0.35 1"/>
      <site name="root_pin_left"/>
    </body>
    <body name="root_carrier_right" childclass="xframe" pos="0.136803 0 0">
      <joint name="root_carrier_right_x" class="slide" axis="1 0 0"/>
      <geom name="root_carrier_right_block" class="visual" size="0.006 0.004 0.004" mass="0.005"
            rgba="0.3 0.3 0.35 1"/>
      <site name="root_pin_right"/>
    </body>

    <!-- The centre pin runs on a spanwise guide on the centreline: it fixes the frame chordwise
         and carries no load while the mechanism is symmetric. -->
    <body name="centre_carrier" childclass="xframe" pos="0 0.04445 0">
      <joint name="centre_guide_y" class="slide" axis="0 1 0"/>
      <geom name="centre_carrier_block" class="visual" size="0.004 0.004 0.004" mass="0.005"
            rgba="0.3 0.3 0.35 1"/>
      <site name="centre_pin"/>
      <!-- leg A: inboard-left to outboard-right, at +theta from +x -->
      <body name="leg_a" quat="0.987688 0 0 0.156434">
        <joint name="leg_a_pivot" class="hinge"/>
        <geom name="leg_a_bar" class="visual" pos="0 0 0.0017" size="0.143843 0.00635 0.0015875"
              density="2700" rgba="0.75 0.75 0.8 1"/>
        <site name="leg_a_inboard_end" pos="-0.143843 0 0"/>
        <site name="leg_a_outboard_end" pos="0.143843 0 0"/>
        <site name="leg_a_pam_inboard" pos="-0.143843 0 0"/>
        <site name="leg_a_pam_outboard" pos="0.143843 0 0"/>
      </body>
      <!-- leg B: inboard-right to outboard-left, at pi - theta from +x (mirror of leg A) -->
      <body name="leg_b" quat="0.156434 0 0 0.987688">
        <joint name="leg_b_pivot" class="hinge"/>
        <geom name="leg_b_bar" class="visual" pos="0 0 -0.0017" size="0.143843 0.00635 0.0015875"
              density="2700" rgba="0.6 0.6 0.7 1"/>
        <site name="leg_b_outboard_end" pos="0.143843 0 0"/>
        <site name="leg_b_inboard_end" pos="-0.143843 0 0"/>
        <site name="leg_b_pam_outboard" pos="0.143843 0 0"/>
        <site name="leg_b_pam_inboard" pos="-0.143843 0 0"/>
      </body>
    </body>

    <body name="cap" childclass="xframe" pos="0 0.0889 0">
      <joint name="cap_slide" class="slide" axis="0 1 0"/>
      <geom name="cap_plate" class="visual" pos="0 0.006 0" size="0.1715 0.005 0.01" mass="0.1"
            rgba="0.2 0.45 0.7 1"/>
      <site name="cap_centre"/>
      <body name="cap_carrier_left" pos="-0.136803 0 0">
        <joint name="cap_carrier_left_x" class="slide" axis="1 0 0"/>
        <geom name="cap_carrier_left_block" class="visual" size="0.006 0.004 0.004" mass="0.005"
              rgba="0.3 0.3 0.35 1"/>
        <site name="cap_pin_left"/>
      </body>
      <body name="cap_carrier_right" pos="0.136803 0 0">
        <joint name="cap_carrier_right_x" class="slide" axis="1 0 0"/>
        <geom name="cap_carrier_right_block" class="visual" size="0.006 0.004 0.004" mass="0.005"
              rgba="0.3 0.3 0.35 1"/>
        <site name="cap_pin_right"/>
      </body>
    </body>
  </worldbody>

  <equality>
    <connect name="pin_root_left" class="xframe" site1="leg_a_inboard_end" site2="root_pin_left"/>
    <connect name="pin_root_right" class="xframe" site1="leg_b_inboard_end" site2="root_pin_right"/>
    <connect name="pin_cap_right" class="xframe" site1="leg_a_outboard_end" site2="cap_pin_right"/>
    <connect name="pin_cap_left" class="xframe" site1="leg_b_outboard_end" site2="cap_pin_left"/>
  </equality>

  <tendon>
    <spatial name="pam_inboard" class="pam">
      <site site="leg_a_pam_inboard"/>
      <site site="leg_b_pam_inboard"/>
    </spatial>
    <spatial name="pam_outboard" class="pam">
      <site site="leg_b_pam_outboard"/>
      <site site="leg_a_pam_outboard"/>
    </spatial>
  </tendon>

  <actuator>
    <motor name="pam_inboard_motor" class="pam" tendon="pam_inboard" gear="-1"/>
    <motor name="pam_outboard_motor" class="pam" tendon="pam_outboard" gear="-1"/>
    <position name="crosshead" class="xframe" joint="cap_slide" kp="2e5" kv="330"
              ctrlrange="-0.09 0.18"/>
  </actuator>

  <keyframe>
    <!-- The 18 deg start: every joint at its reference, PAMs slack, crosshead at zero displacement. -->
    <key name="home" qpos="0 0 0 0 0 0 0 0" ctrl="0 0 0"/>
  </keyframe>
</mujoco>
