<!-- Dual button press: a push button on a vertical panel behind the obstacles, pressed along +x.
     The cap is a slide joint; its snap-action spring is applied in code (hidden stiffness and
     actuation travel); the joint's upper limit is the button's hard stop. -->
<mujoco model="dual_button_press">
  <include file="../assets/common.xml"/>
  <worldbody>
    <body name="button_panel" pos="0.05 0 0">
      <geom name="button_panel" type="box" pos="0.029 0 0.05" size="0.01 0.07 0.05" material="fixture"/>
      <geom name="button_bezel" type="cylinder" pos="0.018 0 0.05" zaxis="1 0 0" size="0.024 0.001" material="fixture"/>
      <body name="button_cap" pos="0 0 0.05">
        <joint name="button" type="slide" axis="1 0 0" range="0 0.012" damping="0.4" armature="0.01" solreflimit="0.004 1"/>
        <geom name="button_cap" type="cylinder" pos="0.01 0 0" zaxis="1 0 0" size="0.016 0.01" material="target" density="300"/>
      </body>
    </body>
  </worldbody>
  <contact>
    <exclude body1="button_panel" body2="button_cap"/>
  </contact>
</mujoco>
