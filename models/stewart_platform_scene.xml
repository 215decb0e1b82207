<mujoco model="stewart_platform scene">
  <include file="stewart_platform.xml"/>
  <statistic center="0 0 1.36364752631" extent="2.72729505261"/>
  <visual>
    <headlight diffuse="0.6 0.6 0.6" ambient="0.3 0.3 0.3" specular="0 0 0"/>
    <rgba haze="0.15 0.25 0.35 1"/>
    <global azimuth="135" elevation="-20"/>
  </visual>
  <asset>
    <texture type="skybox" builtin="gradient" rgb1="0.3 0.5 0.7" rgb2="0 0 0" width="512" height="3072"/>
    <texture type="2d" name="groundplane" builtin="checker" mark="edge" rgb1="0.2 0.3 0.4" rgb2="0.1 0.2 0.3" markrgb="0.8 0.8 0.8" width="300" height="300"/>
    <material name="groundplane" texture="groundplane" texuniform="true" texrepeat="5 5" reflectance="0.2"/>
  </asset>
  <worldbody>
    <light pos="0 0 6.81823763153" dir="0 0 -1" directional="true"/>
    <light pos="2.72729505261 -2.72729505261 5.45459010523" dir="-1 1 -2" diffuse="0.4 0.4 0.4"/>
    <geom name="floor" size="10.9091802105 10.9091802105 0.05" pos="0 0 -0.0690918021045" type="plane" material="groundplane" contype="0" conaffinity="0"/>
  </worldbody>
</mujoco>
