<!-- Tube sorting: four tubes (two red, two blue) go into the rack row of their colour (red row nearer the arms). -->
<mujoco model="cdpr_tube_sorting">
  <include file="bimanual.xml"/>
  <size nuserdata="4"/>  <!-- the tubes' order in the environment state (Task.keep_order) -->
  <asset>
    <material name="tube_red" rgba="0.85 0.15 0.15 1"/>
    <material name="tube_blue" rgba="0.15 0.35 0.9 1"/>
    <material name="cap" rgba="0.95 0.95 0.95 1"/>
    <material name="rack" rgba="0.78 0.80 0.82 1" specular="0.3"/>
  </asset>
  <worldbody>
    <body name="rack" pos="0.15 0 0">
      <geom class="static" type="box" size="0.07500000000000001 0.14500000000000002 0.001" pos="0 0 0.001" material="rack"/>
      <geom class="static" type="box" size="0.005 0.14500000000000002 0.025" pos="-0.070 0 0.025" material="rack"/>
      <geom class="static" type="box" size="0.005 0.14500000000000002 0.025" pos="0.000 0 0.025" material="rack"/>
      <geom class="static" type="box" size="0.005 0.14500000000000002 0.025" pos="0.070 0 0.025" material="rack"/>
      <geom class="static" type="box" size="0.07 0.005 0.025" pos="0 0.140 0.025" material="rack"/>
      <geom class="static" type="box" size="0.07 0.005 0.025" pos="0 0.070 0.025" material="rack"/>
      <geom class="static" type="box" size="0.07 0.005 0.025" pos="0 0.000 0.025" material="rack"/>
      <geom class="static" type="box" size="0.07 0.005 0.025" pos="0 -0.070 0.025" material="rack"/>
      <geom class="static" type="box" size="0.07 0.005 0.025" pos="0 -0.140 0.025" material="rack"/>
      <geom class="zone" size="0.02 0.02 0.0008" pos="-0.035 0.105 0.0028" material="tube_red"/>
      <geom class="zone" size="0.02 0.02 0.0008" pos="-0.035 0.035 0.0028" material="tube_red"/>
      <geom class="zone" size="0.02 0.02 0.0008" pos="-0.035 -0.035 0.0028" material="tube_red"/>
      <geom class="zone" size="0.02 0.02 0.0008" pos="-0.035 -0.105 0.0028" material="tube_red"/>
      <geom class="zone" size="0.02 0.02 0.0008" pos="0.035 0.105 0.0028" material="tube_blue"/>
      <geom class="zone" size="0.02 0.02 0.0008" pos="0.035 0.035 0.0028" material="tube_blue"/>
      <geom class="zone" size="0.02 0.02 0.0008" pos="0.035 -0.035 0.0028" material="tube_blue"/>
      <geom class="zone" size="0.02 0.02 0.0008" pos="0.035 -0.105 0.0028" material="tube_blue"/>
    </body>
    <body name="tube_red_0" pos="0 0 0.06">
      <freejoint name="tube_red_0"/>
      <geom name="tube_red_0" class="object" type="cylinder" size="0.014 0.06" mass="0.03" material="tube_red"/>
      <geom class="zone" type="cylinder" size="0.0145 0.012" pos="0 0 0.05" material="cap"/>
    </body>
    <body name="tube_red_1" pos="0 0 0.06">
      <freejoint name="tube_red_1"/>
      <geom name="tube_red_1" class="object" type="cylinder" size="0.014 0.06" mass="0.03" material="tube_red"/>
      <geom class="zone" type="cylinder" size="0.0145 0.012" pos="0 0 0.05" material="cap"/>
    </body>
    <body name="tube_blue_0" pos="0 0 0.06">
      <freejoint name="tube_blue_0"/>
      <geom name="tube_blue_0" class="object" type="cylinder" size="0.014 0.06" mass="0.03" material="tube_blue"/>
      <geom class="zone" type="cylinder" size="0.0145 0.012" pos="0 0 0.05" material="cap"/>
    </body>
    <body name="tube_blue_1" pos="0 0 0.06">
      <freejoint name="tube_blue_1"/>
      <geom name="tube_blue_1" class="object" type="cylinder" size="0.014 0.06" mass="0.03" material="tube_blue"/>
      <geom class="zone" type="cylinder" size="0.0145 0.012" pos="0 0 0.05" material="cap"/>
    </body>
  </worldbody>
</mujoco>
