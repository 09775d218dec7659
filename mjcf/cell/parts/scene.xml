<!-- The morphing cell on its fixture: includes the cell and adds light and view settings. -->
<mujoco model="morphing cell scene">
  <include file="model.xml"/>

  <statistic center="0 0.07 0" extent="0.4"/>
  <visual>
    <headlight diffuse="0.6 0.6 0.6" ambient="0.3 0.3 0.3" specular="0 0 0"/>
    <global azimuth="-90" elevation="-70"/>
  </visual>

  <worldbody>
    <light name="top" pos="0 0.07 1" dir="0 0 -1" directional="true"/>
  </worldbody>
</mujoco>
