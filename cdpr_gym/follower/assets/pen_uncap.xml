<!-- Pen uncapping: a capped pen lies on the table; one arm holds the barrel, the other pulls the cap off.
     Pen frame: axis along local x (the cap toward +x), origin at the barrel's centre, level when the body is.
     Barrel 11.8 cm long, 1.8 cm across, 12 g; cap 5 cm long, 1.9 cm across, 4 g, slid 2 cm over the barrel's tip.
     The cap rides on the barrel on a slide joint along the axis whose friction (frictionloss 5 N; stiff
     solref/solimp so it holds without creeping) keeps it on against gravity and light pushes; a pull of more than
     5 N along the axis draws it off (the joint's travel, 6 cm, stands in for the cap coming free). -->
<mujoco model="cdpr_pen_uncap">
  <include file="bimanual.xml"/>
  <asset>
    <material name="pen_barrel" rgba="0.12 0.22 0.62 1" specular="0.4"/>
    <material name="pen_cap" rgba="0.90 0.20 0.15 1" specular="0.4"/>
    <material name="pen_tip" rgba="0.75 0.75 0.78 1" specular="0.8"/>
  </asset>
  <worldbody>
    <body name="pen_barrel" pos="0.06 0 0.009">
      <freejoint name="pen_barrel"/>
      <geom name="pen_barrel" class="object" type="capsule" fromto="-0.05 0 0 0.05 0 0" size="0.009" mass="0.012"
            material="pen_barrel"/>
      <geom class="zone" type="cylinder" size="0.0092 0.003" pos="-0.040 0 0" zaxis="1 0 0" material="pen_tip"/>
      <body name="pen_cap" pos="0.064 0 0">
        <joint name="pen_cap" type="slide" axis="1 0 0" range="0 0.06" frictionloss="5" damping="2"
               armature="0.001" solreffriction="0.002 1" solimpfriction="0.9999 0.9999 0.001"
               solreflimit="0.004 1"/>
        <geom name="pen_cap" class="object" type="capsule" fromto="-0.0155 0 0 0.0155 0 0" size="0.0095" mass="0.004"
              material="pen_cap"/>
        <geom class="zone" type="box" size="0.014 0.0015 0.001" pos="-0.002 0 0.0105" material="pen_tip"/>
      </body>
    </body>
  </worldbody>
</mujoco>
