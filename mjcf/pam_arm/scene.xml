<!-- The antagonistic PAM arm with light and a floor; framed for MuJoCo's viewer. -->
<mujoco model="pam_arm scene">
  <include file="model.xml"/>

  <statistic center="0 0 0" extent="0.35"/>
  <visual>
    <headlight diffuse="0.6 0.6 0.6" ambient="0.3 0.3 0.3" specular="0 0 0"/>
    <global azimuth="-90" elevation="-60"/>
  </visual>

  <worldbody>
    <light name="top" pos="0 0 1" dir="0 0 -1" directional="true"/>
    <geom name="floor" type="plane" pos="0 0 -0.06" size="0.5 0.5 0.01" rgba="0.25 0.3 0.35 1"
          contype="0" conaffinity="0"/>
    <camera name="overview" pos="0.025 -0.45 0.45" xyaxes="1 0 0 0 0.707 0.707"/>
  </worldbody>
</mujoco>
