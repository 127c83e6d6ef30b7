<!-- Dual switch toggle: a slide switch behind the obstacles whose handle is pushed along +x through its
     over-centre detent into the other position. The detent force (hidden strength) is applied in code;
     the slide joint's range is the switch's end stops. -->
<mujoco model="dual_switch_toggle">
  <include file="../assets/common.xml"/>
  <worldbody>
    <body name="switch_base" pos="0.05 0 0">
      <geom name="switch_base" type="box" pos="0.014 0 0.012" size="0.03 0.03 0.012" material="fixture"/>
      <geom name="switch_rail_l" type="box" pos="0.014 0.022 0.027" size="0.03 0.006 0.003" material="fixture"/>
      <geom name="switch_rail_r" type="box" pos="0.014 -0.022 0.027" size="0.03 0.006 0.003" material="fixture"/>
      <body name="switch_slider" pos="0 0 0.05">
        <joint name="switch" type="slide" axis="1 0 0" range="-0.001 0.023" damping="4" armature="0.05" solreflimit="0.004 1"/>
        <geom name="switch_handle" type="box" pos="0.006 0 0" size="0.006 0.014 0.02" material="target" density="600"/>
        <geom name="switch_cap" type="box" pos="0.006 0 0.021" size="0.007 0.015 0.002" material="accent" density="600"/>
      </body>
    </body>
  </worldbody>
  <contact>
    <exclude body1="switch_base" body2="switch_slider"/>
  </contact>
</mujoco>
