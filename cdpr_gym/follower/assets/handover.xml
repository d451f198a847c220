<!-- Bimanual handover: the right arm picks the bar, hands it to the left arm, which places it on the zone. -->
<mujoco model="cdpr_handover">
  <include file="bimanual.xml"/>
  <size nuserdata="1"/>
  <asset>
    <material name="bar" rgba="0.95 0.78 0.15 1"/>
    <material name="zone_bar" rgba="0.95 0.78 0.15 0.35"/>
  </asset>
  <worldbody>
    <body name="zone_bar" mocap="true" pos="0.1 0.3 0">
      <geom class="zone" size="0.04 0.10 0.0008" pos="0 0 0.0008" material="zone_bar"/>
    </body>
    <body name="bar" pos="0.1 -0.25 0.015">
      <freejoint name="bar"/>
      <geom name="bar" class="object" type="box" size="0.015 0.08 0.015" mass="0.08" material="bar"/>
    </body>
  </worldbody>
</mujoco>
