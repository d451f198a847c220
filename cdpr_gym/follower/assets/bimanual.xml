<!-- Bimanual follower: two 8-DoF arms (rail carriage + 6R + parallel gripper) and a pan-tilt head camera.
     World frame: table top at z = 0, x forward (away from the rails), y to the left. Units m, kg, rad.
     Gripper site frame: -z = approach (finger) direction, y = finger opening axis; identity = pointing down.
     The two arms are identical up to their name prefix and rail position. -->
<mujoco model="cdpr_follower">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.001" integrator="implicitfast" cone="elliptic" impratio="10">
    <flag multiccd="enable"/>
  </option>
  <visual>
    <global offwidth="1280" offheight="960" azimuth="180" elevation="-30"/>
    <quality shadowsize="1024" offsamples="0"/>
    <headlight ambient="0.35 0.35 0.35" diffuse="0.5 0.5 0.5" specular="0.1 0.1 0.1"/>
    <map znear="0.01"/>
  </visual>
  <asset>
    <texture name="sky" type="skybox" builtin="gradient" rgb1="0.45 0.55 0.65" rgb2="0.1 0.12 0.15" width="256" height="256"/>
    <texture name="floor" type="2d" builtin="checker" rgb1="0.28 0.30 0.33" rgb2="0.22 0.24 0.27" width="256" height="256"/>
    <texture name="wood" type="2d" builtin="flat" rgb1="0.62 0.50 0.36" width="64" height="64" mark="random" markrgb="0.58 0.46 0.33" random="0.2"/>
    <material name="floor" texture="floor" texrepeat="8 8"/>
    <material name="table" texture="wood" texrepeat="4 4" rgba="0.95 0.92 0.88 1"/>
    <material name="metal" rgba="0.55 0.57 0.6 1" specular="0.6" shininess="0.6"/>
    <material name="dark" rgba="0.18 0.19 0.21 1" specular="0.3"/>
    <material name="light" rgba="0.82 0.83 0.85 1" specular="0.4"/>
    <material name="left_arm" rgba="0.93 0.55 0.16 1" specular="0.4"/>
    <material name="right_arm" rgba="0.20 0.55 0.85 1" specular="0.4"/>
    <material name="pad" rgba="0.12 0.12 0.12 1"/>
    <material name="head" rgba="0.25 0.25 0.28 1"/>
    <material name="lens" rgba="0.05 0.05 0.08 1" specular="1"/>
  </asset>
  <default>
    <default class="arm">
      <joint type="hinge" damping="2.0" armature="0.05"/>
      <default class="wrist">
        <joint damping="0.5" armature="0.01"/>
      </default>
      <default class="rail">
        <joint type="slide" axis="0 1 0" range="-0.15 0.15" damping="20" armature="1.0"/>
      </default>
      <default class="finger">
        <joint type="slide" range="0 0.04" damping="2" armature="0.01"/>
      </default>
      <default class="vis">
        <geom contype="0" conaffinity="0" group="2" density="0"/>
      </default>
      <default class="palm">
        <geom contype="4" conaffinity="1" group="2" density="0"/>
      </default>
      <default class="pad">
        <geom contype="4" conaffinity="1" group="2" density="0" material="pad" friction="2.0 0.02 0.001"
              condim="4" solref="0.004 1" solimp="0.95 0.99 0.001"/>
      </default>
    </default>
    <default class="static">
      <geom contype="1" conaffinity="0" group="1"/>
    </default>
    <default class="object">
      <geom contype="2" conaffinity="7" group="0" condim="4" friction="1.0 0.01 0.001" solref="0.004 1"
            solimp="0.95 0.99 0.001"/>
    </default>
    <default class="zone">
      <geom type="box" contype="0" conaffinity="0" group="0"/>
    </default>
    <position ctrllimited="true" forcelimited="true"/>
    <default class="act_rail">
      <position kp="3000" kv="300" inheritrange="1" forcerange="-200 200"/>
    </default>
    <default class="act_big">
      <position kp="600" kv="40" inheritrange="1" forcerange="-80 80"/>
    </default>
    <default class="act_small">
      <position kp="150" kv="6" inheritrange="1" forcerange="-20 20"/>
    </default>
    <default class="act_finger">
      <position kp="800" kv="20" inheritrange="1" forcerange="-15 15"/>
    </default>
  </default>

  <worldbody>
    <light name="key" pos="0.6 0.4 2.0" dir="-0.3 -0.2 -1" diffuse="0.7 0.7 0.68" castshadow="true"/>
    <light name="fill" pos="-0.8 -0.6 1.6" dir="0.4 0.3 -1" diffuse="0.25 0.25 0.28" castshadow="false"/>
    <geom name="floor" type="plane" size="3 3 0.05" pos="0 0 -0.75" material="floor" class="static"/>
    <geom name="table" type="box" size="0.45 0.75 0.02" pos="0.0 0 -0.02" material="table" class="static"/>
    <geom class="static" type="box" size="0.03 0.03 0.365" pos="0.40 0.70 -0.405" material="metal" contype="0"/>
    <geom class="static" type="box" size="0.03 0.03 0.365" pos="0.40 -0.70 -0.405" material="metal" contype="0"/>
    <geom class="static" type="box" size="0.03 0.03 0.365" pos="-0.40 0.70 -0.405" material="metal" contype="0"/>
    <geom class="static" type="box" size="0.03 0.03 0.365" pos="-0.40 -0.70 -0.405" material="metal" contype="0"/>
    <geom name="left_rail" class="static" type="box" size="0.03 0.24 0.01" pos="-0.30 0.30 0.01" material="metal" contype="0"/>
    <geom name="right_rail" class="static" type="box" size="0.03 0.24 0.01" pos="-0.30 -0.30 0.01" material="metal" contype="0"/>
    <camera name="overview" pos="1.25 0 0.95" xyaxes="0 1 0 -0.6 0 0.8" fovy="55"/>

    <body name="left_carriage" pos="-0.30 0.30 0.035" childclass="arm">
      <inertial pos="0 0 0" mass="2.0" diaginertia="0.01 0.01 0.01"/>
      <joint name="left_rail" class="rail"/>
      <geom class="vis" type="box" size="0.06 0.06 0.015" material="dark"/>
      <body name="left_base" pos="0 0 0.015" gravcomp="1">
        <inertial pos="0 0 0.05" mass="1.0" diaginertia="0.004 0.004 0.003"/>
        <joint name="left_j1" axis="0 0 1" range="-2.6 2.6"/>
        <geom class="vis" type="cylinder" size="0.05 0.05" pos="0 0 0.05" material="left_arm"/>
        <body name="left_upper" pos="0 0 0.12" gravcomp="1">
          <inertial pos="0 0 0.16" mass="0.8" diaginertia="0.008 0.008 0.001"/>
          <joint name="left_j2" axis="0 1 0" range="-1.6 1.9"/>
          <geom class="vis" type="cylinder" size="0.045 0.035" zaxis="0 1 0" material="dark"/>
          <geom class="vis" type="capsule" fromto="0 0 0 0 0 0.32" size="0.032" material="left_arm"/>
          <body name="left_elbow" pos="0 0 0.32" gravcomp="1">
            <inertial pos="0.07 0 0" mass="0.5" diaginertia="0.001 0.003 0.003"/>
            <joint name="left_j3" axis="0 1 0" range="-1.4 2.8"/>
            <geom class="vis" type="cylinder" size="0.038 0.032" zaxis="0 1 0" material="dark"/>
            <geom class="vis" type="capsule" fromto="0 0 0 0.14 0 0" size="0.027" material="left_arm"/>
            <body name="left_forearm" pos="0.14 0 0" gravcomp="1">
              <inertial pos="0.07 0 0" mass="0.4" diaginertia="0.0005 0.002 0.002"/>
              <joint name="left_j4" axis="1 0 0" range="-2.8 2.8" class="wrist"/>
              <geom class="vis" type="capsule" fromto="0 0 0 0.16 0 0" size="0.024" material="light"/>
              <body name="left_wrist" pos="0.16 0 0" gravcomp="1">
                <inertial pos="0.02 0 0" mass="0.2" diaginertia="0.0002 0.0002 0.0002"/>
                <joint name="left_j5" axis="0 1 0" range="-2.0 2.2" class="wrist"/>
                <geom class="vis" type="cylinder" size="0.028 0.026" zaxis="0 1 0" material="dark"/>
                <body name="left_hand" pos="0.04 0 0" gravcomp="1">
                  <inertial pos="0.03 0 0" mass="0.3" diaginertia="0.0004 0.0004 0.0004"/>
                  <joint name="left_j6" axis="1 0 0" range="-3.1 3.1" class="wrist"/>
                  <geom class="palm" type="box" size="0.02 0.055 0.022" pos="0.03 0 0" material="left_arm"/>
                  <geom class="vis" type="cylinder" size="0.026 0.012" pos="0.005 0 0" zaxis="1 0 0" material="dark"/>
                  <site name="left_gripper" pos="0.09 0 0" quat="0.70710678 0 -0.70710678 0" size="0.006" rgba="1 1 0 0.0"/>
                  <camera name="left_wrist" pos="0.05 0 0.055" xyaxes="0 -1 0 0.3 0 0.954" fovy="70"/>
                  <body name="left_finger_a" pos="0.05 0 0" gravcomp="1">
                    <inertial pos="0.03 0.01 0" mass="0.03" diaginertia="1e-5 1e-5 1e-5"/>
                    <joint name="left_finger_a" class="finger" axis="0 1 0"/>
                    <geom class="vis" type="box" size="0.02 0.006 0.012" pos="0.0 0.012 0" material="dark"/>
                    <geom name="left_pad_a" class="pad" type="box" size="0.025 0.006 0.012" pos="0.04 0.006 0"/>
                  </body>
                  <body name="left_finger_b" pos="0.05 0 0" gravcomp="1">
                    <inertial pos="0.03 -0.01 0" mass="0.03" diaginertia="1e-5 1e-5 1e-5"/>
                    <joint name="left_finger_b" class="finger" axis="0 -1 0"/>
                    <geom class="vis" type="box" size="0.02 0.006 0.012" pos="0.0 -0.012 0" material="dark"/>
                    <geom name="left_pad_b" class="pad" type="box" size="0.025 0.006 0.012" pos="0.04 -0.006 0"/>
                  </body>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>
    </body>

    <body name="right_carriage" pos="-0.30 -0.30 0.035" childclass="arm">
      <inertial pos="0 0 0" mass="2.0" diaginertia="0.01 0.01 0.01"/>
      <joint name="right_rail" class="rail"/>
      <geom class="vis" type="box" size="0.06 0.06 0.015" material="dark"/>
      <body name="right_base" pos="0 0 0.015" gravcomp="1">
        <inertial pos="0 0 0.05" mass="1.0" diaginertia="0.004 0.004 0.003"/>
        <joint name="right_j1" axis="0 0 1" range="-2.6 2.6"/>
        <geom class="vis" type="cylinder" size="0.05 0.05" pos="0 0 0.05" material="right_arm"/>
        <body name="right_upper" pos="0 0 0.12" gravcomp="1">
          <inertial pos="0 0 0.16" mass="0.8" diaginertia="0.008 0.008 0.001"/>
          <joint name="right_j2" axis="0 1 0" range="-1.6 1.9"/>
          <geom class="vis" type="cylinder" size="0.045 0.035" zaxis="0 1 0" material="dark"/>
          <geom class="vis" type="capsule" fromto="0 0 0 0 0 0.32" size="0.032" material="right_arm"/>
          <body name="right_elbow" pos="0 0 0.32" gravcomp="1">
            <inertial pos="0.07 0 0" mass="0.5" diaginertia="0.001 0.003 0.003"/>
            <joint name="right_j3" axis="0 1 0" range="-1.4 2.8"/>
            <geom class="vis" type="cylinder" size="0.038 0.032" zaxis="0 1 0" material="dark"/>
            <geom class="vis" type="capsule" fromto="0 0 0 0.14 0 0" size="0.027" material="right_arm"/>
            <body name="right_forearm" pos="0.14 0 0" gravcomp="1">
              <inertial pos="0.07 0 0" mass="0.4" diaginertia="0.0005 0.002 0.002"/>
              <joint name="right_j4" axis="1 0 0" range="-2.8 2.8" class="wrist"/>
              <geom class="vis" type="capsule" fromto="0 0 0 0.16 0 0" size="0.024" material="light"/>
              <body name="right_wrist" pos="0.16 0 0" gravcomp="1">
                <inertial pos="0.02 0 0" mass="0.2" diaginertia="0.0002 0.0002 0.0002"/>
                <joint name="right_j5" axis="0 1 0" range="-2.0 2.2" class="wrist"/>
                <geom class="vis" type="cylinder" size="0.028 0.026" zaxis="0 1 0" material="dark"/>
                <body name="right_hand" pos="0.04 0 0" gravcomp="1">
                  <inertial pos="0.03 0 0" mass="0.3" diaginertia="0.0004 0.0004 0.0004"/>
                  <joint name="right_j6" axis="1 0 0" range="-3.1 3.1" class="wrist"/>
                  <geom class="palm" type="box" size="0.02 0.055 0.022" pos="0.03 0 0" material="right_arm"/>
                  <geom class="vis" type="cylinder" size="0.026 0.012" pos="0.005 0 0" zaxis="1 0 0" material="dark"/>
                  <site name="right_gripper" pos="0.09 0 0" quat="0.70710678 0 -0.70710678 0" size="0.006" rgba="1 1 0 0.0"/>
                  <camera name="right_wrist" pos="0.05 0 0.055" xyaxes="0 -1 0 0.3 0 0.954" fovy="70"/>
                  <body name="right_finger_a" pos="0.05 0 0" gravcomp="1">
                    <inertial pos="0.03 0.01 0" mass="0.03" diaginertia="1e-5 1e-5 1e-5"/>
                    <joint name="right_finger_a" class="finger" axis="0 1 0"/>
                    <geom class="vis" type="box" size="0.02 0.006 0.012" pos="0.0 0.012 0" material="dark"/>
                    <geom name="right_pad_a" class="pad" type="box" size="0.025 0.006 0.012" pos="0.04 0.006 0"/>
                  </body>
                  <body name="right_finger_b" pos="0.05 0 0" gravcomp="1">
                    <inertial pos="0.03 -0.01 0" mass="0.03" diaginertia="1e-5 1e-5 1e-5"/>
                    <joint name="right_finger_b" class="finger" axis="0 -1 0"/>
                    <geom class="vis" type="box" size="0.02 0.006 0.012" pos="0.0 -0.012 0" material="dark"/>
                    <geom name="right_pad_b" class="pad" type="box" size="0.025 0.006 0.012" pos="0.04 -0.006 0"/>
                  </body>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>
    </body>

    <body name="head_mast" pos="-0.55 0 0">
      <geom class="vis" type="cylinder" size="0.025 0.85" pos="0 0 0.10" material="dark"/>
      <geom class="vis" type="box" size="0.12 0.12 0.01" pos="0 0 -0.74" material="dark"/>
      <body name="head_pan" pos="0 0 0.95" gravcomp="1">
        <inertial pos="0 0 0" mass="0.2" diaginertia="0.0003 0.0003 0.0003"/>
        <joint name="head_pan" axis="0 0 1" range="-1.2 1.2" damping="0.5" armature="0.01"/>
        <geom class="vis" type="cylinder" size="0.03 0.02" material="light"/>
        <body name="head_tilt" pos="0 0 0.05" gravcomp="1">
          <inertial pos="0 0 0" mass="0.3" diaginertia="0.0004 0.0004 0.0004"/>
          <joint name="head_tilt" axis="0 1 0" range="-0.3 1.4" damping="0.5" armature="0.01"/>
          <geom class="vis" type="box" size="0.03 0.06 0.025" material="head"/>
          <geom class="vis" type="cylinder" size="0.012 0.006" pos="0.031 0.025 0" zaxis="1 0 0" material="lens"/>
          <geom class="vis" type="cylinder" size="0.012 0.006" pos="0.031 -0.025 0" zaxis="1 0 0" material="lens"/>
          <camera name="head" pos="0.035 0 0" xyaxes="0 -1 0 0 0 1" fovy="62"/>
        </body>
      </body>
    </body>
  </worldbody>

  <actuator>
    <position name="left_rail" joint="left_rail" class="act_rail"/>
    <position name="left_j1" joint="left_j1" class="act_big"/>
    <position name="left_j2" joint="left_j2" class="act_big"/>
    <position name="left_j3" joint="left_j3" class="act_big"/>
    <position name="left_j4" joint="left_j4" class="act_small"/>
    <position name="left_j5" joint="left_j5" class="act_small"/>
    <position name="left_j6" joint="left_j6" class="act_small"/>
    <position name="left_finger_a" joint="left_finger_a" class="act_finger"/>
    <position name="left_finger_b" joint="left_finger_b" class="act_finger"/>

    <position name="right_rail" joint="right_rail" class="act_rail"/>
    <position name="right_j1" joint="right_j1" class="act_big"/>
    <position name="right_j2" joint="right_j2" class="act_big"/>
    <position name="right_j3" joint="right_j3" class="act_big"/>
    <position name="right_j4" joint="right_j4" class="act_small"/>
    <position name="right_j5" joint="right_j5" class="act_small"/>
    <position name="right_j6" joint="right_j6" class="act_small"/>
    <position name="right_finger_a" joint="right_finger_a" class="act_finger"/>
    <position name="right_finger_b" joint="right_finger_b" class="act_finger"/>

    <position name="head_pan" joint="head_pan" kp="20" kv="1" inheritrange="1" forcerange="-5 5"/>
    <position name="head_tilt" joint="head_tilt" kp="20" kv="1" inheritrange="1" forcerange="-5 5"/>
  </actuator>
</mujoco>
