<!-- Skin sample scene: includes the shared settings and adds light and view settings. -->
<mujoco model="skin sample scene">
  <include file="model.xml"/>

  <statistic center="0 0 0" extent="0.25"/>
  <visual>
    <headlight diffuse="0.6 0.6 0.6" ambient="0.3 0.3 0.3" specular="0 0 0"/>
  </visual>

  <worldbody>
    <light name="top" pos="0 0 1" dir="0 0 -1" directional="true"/>
  </worldbody>
</mujoco>
