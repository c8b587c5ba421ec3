<!--
  bivla workcell (without the arms and the task spots). services/simulator/assets.py attaches
  robot.xml twice (prefixes "follower/" at the follower_mount frame, "leader/" at leader_mount)
  and adds the task's spots and balls, see services/simulator/layout.py.

  World frame: origin at the follower base on the table top, +x forward, z up. The overhead
  camera's image "up" is world +y, its image "right" is world +x.
-->
<mujoco model="bivla workcell">
  <compiler angle="radian" autolimits="true"/>

  <option timestep="0.001" cone="elliptic" impratio="10" integrator="implicitfast"/>

  <visual>
    <!-- DESIGN section 7: no shadow map, no multisampling (40 ms -> 0.5 ms a frame on CPU). -->
    <quality shadowsize="0" offsamples="0"/>
    <headlight diffuse="0.3 0.3 0.3" ambient="0.25 0.25 0.25" specular="0 0 0"/>
    <global offwidth="640" offheight="360" azimuth="150" elevation="-30"/>
  </visual>

  <statistic center="0.15 0 0.1" extent="0.6"/>

  <asset>
    <material name="table" rgba="0.62 0.56 0.48 1"/>
    <material name="floor" rgba="0.3 0.32 0.35 1"/>
  </asset>

  <worldbody>
    <light name="top" pos="0.15 0 1.2" dir="0 0 -1" directional="true" castshadow="false"
           diffuse="0.45 0.45 0.45"/>
    <geom name="floor" type="plane" pos="0 0 -0.75" size="2 2 0.05" material="floor"
          contype="0" conaffinity="0"/>
    <geom name="table" type="box" pos="0.15 0 -0.02" size="0.4 0.4 0.02" material="table"
          contype="1" conaffinity="1" condim="3" friction="1 0.005 0.0001"/>
    <camera name="overhead" pos="0.16 0 0.5" xyaxes="1 0 0 0 1 0" fovy="45"/>
    <frame name="follower_mount" pos="0 0 0"/>
    <!-- The leader stands off the table, far from every camera; its geoms are hidden (group 5)
         and collide with nothing. -->
    <frame name="leader_mount" pos="0 -1.2 0"/>
  </worldbody>
</mujoco>
