<!-- Shared scene of every fardp task: physics options, table, the impedance carriage with its tool and
     F/T site, the two cameras, and the three knockable obstacles in front of the target (two front
     blocks and a centre post). Task files include this and add their own object. Body positions here
     are nominal: the task code moves them per episode. -->
<mujoco>
  <compiler angle="radian" autolimits="true"/>
  <!-- 2 ms steps with implicitfast: position actuators behave as an exact spring-damper. -->
  <option timestep="0.002" integrator="implicitfast" cone="elliptic" impratio="1"/>
  <visual>
    <!-- shadows and multisampling cost ~20x per frame on llvmpipe; keep them off -->
    <quality shadowsize="0" offsamples="0"/>
    <global offwidth="640" offheight="640"/>
    <headlight ambient="0.45 0.45 0.45" diffuse="0.5 0.5 0.5" specular="0 0 0"/>
  </visual>
  <asset>
    <texture name="grid" type="2d" builtin="checker" rgb1="0.82 0.80 0.76" rgb2="0.74 0.72 0.68" width="256" height="256"/>
    <material name="table" texture="grid" texrepeat="8 8"/>
    <material name="tool" rgba="0.25 0.25 0.3 1"/>
    <material name="block" rgba="0.85 0.35 0.2 1"/>
    <material name="post" rgba="0.9 0.65 0.15 1"/>
    <material name="fixture" rgba="0.45 0.5 0.55 1"/>
    <material name="target" rgba="0.2 0.55 0.85 1"/>
    <material name="accent" rgba="0.15 0.75 0.35 1"/>
  </asset>
  <default>
    <geom friction="0.6 0.005 0.0001" solref="0.01 1" solimp="0.95 0.99 0.001"/>
    <default class="obstacle">
      <geom type="box" density="400" friction="0.5 0.005 0.0001"/>
    </default>
  </default>
  <worldbody>
    <light name="top" pos="0 0 1.2" dir="0 0 -1" diffuse="0.6 0.6 0.6" castshadow="false"/>
    <geom name="table" type="box" pos="0 0 -0.02" size="0.5 0.4 0.02" material="table"/>
    <body name="view_target" pos="-0.04 0 0.03"/>
    <camera name="third" mode="targetbody" target="view_target" pos="-0.48 -0.34 0.42" fovy="45"/>

    <!-- Cartesian impedance carriage: three slide joints whose positions are the TCP position. -->
    <body name="carriage" pos="0 0 0" gravcomp="1">
      <joint name="carriage_x" type="slide" axis="1 0 0" damping="0"/>
      <joint name="carriage_y" type="slide" axis="0 1 0" damping="0"/>
      <joint name="carriage_z" type="slide" axis="0 0 1" damping="0"/>
      <inertial pos="0 0 0.1" mass="1.0" diaginertia="0.01 0.01 0.01"/>
      <!-- joint-less tool: the force/torque sensor on its site reads what the carriage applies to it -->
      <body name="tool" gravcomp="1">
        <site name="ft_site" pos="0 0 0.12" size="0.006"/>
        <site name="tcp" pos="0 0 0" size="0.004" rgba="1 0 0 1"/>
        <!-- a slippery (PTFE-like) tip: the tool-object friction is then the object's own, a hidden parameter -->
        <geom name="tool_tip" type="sphere" size="0.01" material="tool" friction="0.05 0.005 0.0001" density="2000"/>
        <geom name="tool_shaft" type="capsule" fromto="0 0 0.012 0 0 0.12" size="0.007" material="tool" density="1000"/>
        <geom name="tool_flange" type="cylinder" pos="0 0 0.13" size="0.02 0.01" material="fixture" density="500"/>
        <camera name="wrist" pos="-0.07 0 0.14" xyaxes="0 -1 0 0.6 0 0.8" fovy="70"/>
      </body>
    </body>

    <!-- obstacles: two front blocks and a centre post on the centre line (so the mean of the
         four lanes runs into the post). Free bodies: a knocked obstacle is detected by its motion. -->
    <body name="front_block_right" pos="-0.10 -0.075 0.06">
      <freejoint name="front_block_right"/>
      <geom name="front_block_right" class="obstacle" size="0.02 0.02 0.06" material="block"/>
    </body>
    <body name="front_block_left" pos="-0.10 0.075 0.06">
      <freejoint name="front_block_left"/>
      <geom name="front_block_left" class="obstacle" size="0.02 0.02 0.06" material="block"/>
    </body>
    <body name="center_post" pos="-0.10 0 0.06">
      <freejoint name="center_post"/>
      <geom name="center_post" class="obstacle" size="0.02 0.015 0.06" material="post"/>
    </body>
  </worldbody>
  <actuator>
    <!-- kp*lambda = 0.1 (lambda = 1e-4): well below the 100 Hz oscillation limit kp*lambda ~ 1 -->
    <position name="act_x" joint="carriage_x" kp="1000" kv="60"/>
    <position name="act_y" joint="carriage_y" kp="1000" kv="60"/>
    <position name="act_z" joint="carriage_z" kp="1000" kv="60"/>
  </actuator>
  <sensor>
    <force name="ft_force" site="ft_site"/>
    <torque name="ft_torque" site="ft_site"/>
  </sensor>
</mujoco>
