<!-- X-frame on the bench: includes the linkage and adds light, floor and a camera. -->
<mujoco model="xframe scene">
  <include file="model.xml"/>

  <statistic center="0 0.07 0" extent="0.35"/>

  <visual>
    <headlight diffuse="0.6 0.6 0.6" ambient="0.3 0.3 0.3" specular="0 0 0"/>
    <global azimuth="-90" elevation="-70"/>
  </visual>

  <asset>
    <texture name="grid" type="2d" builtin="checker" rgb1="0.2 0.3 0.4" rgb2="0.1 0.2 0.3"
             width="512" height="512" mark="edge" markrgb="0.8 0.8 0.8"/>
    <material name="grid" texture="grid" texrepeat="8 8" reflectance="0.1"/>
  </asset>

  <worldbody>
    <light name="top" pos="0 0.07 1" dir="0 0 -1" directional="true"/>
    <geom name="floor" type="plane" pos="0 0 -0.05" size="0.5 0.5 0.01" material="grid"
          contype="0" conaffinity="0"/>
    <camera name="top" pos="0 0.07 0.6" xyaxes="1 0 0 0 1 0"/>
  </worldbody>
</mujoco>
