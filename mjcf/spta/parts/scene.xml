<!-- SPTA scene: the model plus lights, a camera and the lab table it is clamped to. -->
<mujoco model="spta_scene">
  <include file="model.xml"/>

  <statistic center="0 0 0.2" extent="0.5"/>

  <visual>
    <headlight diffuse="0.6 0.6 0.6" ambient="0.3 0.3 0.3" specular="0 0 0"/>
    <global azimuth="120" elevation="-20"/>
  </visual>

  <asset>
    <material name="table" rgba="0.35 0.30 0.25 1"/>
  </asset>

  <worldbody>
    <light name="key_light" pos="0.3 -0.5 1.0" dir="-0.3 0.5 -1" directional="true"/>
    <camera name="front" pos="0.15 -0.75 0.25" xyaxes="1 0.2 0 0 0 1"/>
    <geom name="lab_table" type="plane" size="0.5 0.5 0.01" material="table"
          contype="0" conaffinity="0" group="0"/>
  </worldbody>
</mujoco>
