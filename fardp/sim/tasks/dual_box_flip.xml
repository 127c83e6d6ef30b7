<!-- Dual box flip: a box lying behind the obstacles with its front bottom edge against the fixture's low
     stopper. Pushed on its back face along +x it pivots about that edge, tips over its balance point and
     comes to rest leaning on the fixture. The pivot is a hinge (pivoting about a stopper edge, made
     exact); mass, centre of mass and friction are set per episode in code. -->
<mujoco model="dual_box_flip">
  <include file="../assets/common.xml"/>
  <worldbody>
    <body name="box_fixture" pos="0.05 0 0">
      <geom name="box_stopper" type="box" pos="0.004 0 0.004" size="0.004 0.05 0.004" material="fixture"/>
      <!-- the backstop the flipped box leans on (its face matches the hinge's upper limit) -->
      <geom name="box_backstop" type="box" pos="0.0573 0 0.0530" euler="0 1.15 0" size="0.03 0.05 0.003" material="fixture" contype="0" conaffinity="0"/>
      <body name="box" pos="0 0 0">
        <joint name="box" type="hinge" axis="0 1 0" range="0 1.15" damping="0.002" armature="0.0002" solreflimit="0.005 1"/>
        <inertial pos="-0.025 0 0.035" mass="0.5" diaginertia="0.0003 0.0003 0.0003"/>
        <geom name="box" type="box" pos="-0.025 0 0.035" size="0.025 0.035 0.035" material="target" friction="0.4 0.005 0.0001"/>
        <geom name="box_label" type="box" pos="-0.0505 0 0.035" size="0.0005 0.02 0.02" material="accent" contype="0" conaffinity="0"/>
      </body>
    </body>
  </worldbody>
  <contact>
    <!-- the hinge already holds the box on the table edge; table contact would fight it -->
    <exclude body1="world" body2="box"/>
    <exclude body1="box_fixture" body2="box"/>
  </contact>
</mujoco>
