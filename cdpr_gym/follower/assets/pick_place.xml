<!-- Bimanual pick-and-place: each arm moves its cube onto the zone of the same colour. -->
<mujoco model="cdpr_pick_place">
  <include file="bimanual.xml"/>
  <asset>
    <material name="cube_left" rgba="0.85 0.18 0.15 1"/>
    <material name="cube_right" rgba="0.15 0.65 0.25 1"/>
    <material name="zone_left" rgba="0.85 0.18 0.15 0.35"/>
    <material name="zone_right" rgba="0.15 0.65 0.25 0.35"/>
  </asset>
  <worldbody>
    <body name="zone_left" mocap="true" pos="0.1 0.35 0">
      <geom class="zone" size="0.04 0.04 0.0008" pos="0 0 0.0008" material="zone_left"/>
    </body>
    <body name="zone_right" mocap="true" pos="0.1 -0.35 0">
      <geom class="zone" size="0.04 0.04 0.0008" pos="0 0 0.0008" material="zone_right"/>
    </body>
    <body name="cube_left" pos="0.1 0.2 0.02">
      <freejoint name="cube_left"/>
      <geom name="cube_left" class="object" type="box" size="0.02 0.02 0.02" mass="0.05" material="cube_left"/>
    </body>
    <body name="cube_right" pos="0.1 -0.2 0.02">
      <freejoint name="cube_right"/>
      <geom name="cube_right" class="object" type="box" size="0.02 0.02 0.02" mass="0.05" material="cube_right"/>
    </body>
  </worldbody>
</mujoco>
