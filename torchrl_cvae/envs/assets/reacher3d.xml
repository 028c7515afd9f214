<!--
  Reacher3D: a 7-DoF arm (PR2-like joint layout) reaching a free-floating goal in 3D.

  Written for torchrl_cvae from the description of PETS's reacher task (Chua et al., 2018):
  no gravity, RK4 with timestep 0.01 (frame_skip 2 in Python gives dt 0.02), seven motors with
  ctrlrange [-20, 20], and a goal moved by three slide joints. Link lengths: 0.1 (shoulder
  offset), 0.4 (upper arm), 0.321 (forearm), 0.16828 (wrist to fingertip); the shoulder sits
  at y = -0.188.

  Kinematic convention (used verbatim by torchrl_cvae.envs.reacher3d.reacher3d_fingertip):
  every body frame is aligned with the world at zero joint angles, the arm points along +x,
  and the joints alternate z (pan), y (flex/lift) and x (roll) axes.

  The goal slide joints use `ref` so that their qpos is the goal's world position:
  qpos[7:10] == goal xyz, with the default goal at (0, 0.25, 0).

  Nothing collides: the arm moves freely through the goal marker and the floor is visual only.
-->
<mujoco model="reacher3d">
  <compiler angle="radian" inertiafromgeom="true" autolimits="true"/>
  <option gravity="0 0 0" integrator="RK4" timestep="0.01"/>

  <default>
    <joint type="hinge" damping="1" armature="0.04"/>
    <geom type="capsule" contype="0" conaffinity="0" density="1000" rgba="0.35 0.45 0.6 1"/>
    <motor ctrlrange="-20 20" gear="1"/>
  </default>

  <visual>
    <global offwidth="640" offheight="480"/>
  </visual>

  <asset>
    <texture name="grid" type="2d" builtin="checker" rgb1="0.85 0.85 0.85" rgb2="0.7 0.7 0.7"
             width="256" height="256"/>
    <material name="grid" texture="grid" texrepeat="8 8"/>
  </asset>

  <worldbody>
    <light name="top" pos="0 0 2" dir="0 0 -1" diffuse="0.8 0.8 0.8"/>
    <geom name="floor" type="plane" pos="0 0 -0.6" size="1.5 1.5 0.05" material="grid"/>
    <geom name="base" type="cylinder" pos="0 -0.188 -0.3" size="0.06 0.3" rgba="0.3 0.3 0.3 1"/>

    <body name="shoulder_pan_link" pos="0 -0.188 0">
      <joint name="shoulder_pan" axis="0 0 1" range="-2.2 2.2"/>
      <geom name="shoulder" type="sphere" size="0.08"/>
      <geom name="shoulder_offset" fromto="0 0 0 0.1 0 0" size="0.05"/>

      <body name="shoulder_lift_link" pos="0.1 0 0">
        <joint name="shoulder_lift" axis="0 1 0" range="-0.55 1.4"/>
        <geom name="shoulder_lift" type="sphere" size="0.06" rgba="0.6 0.35 0.3 1"/>

        <body name="upper_arm_roll_link" pos="0 0 0">
          <joint name="upper_arm_roll" axis="1 0 0" range="-1.6 1.6"/>
          <geom name="upper_arm" fromto="0 0 0 0.4 0 0" size="0.05"/>

          <body name="elbow_flex_link" pos="0.4 0 0">
            <joint name="elbow_flex" axis="0 1 0" range="-2.3 0.1"/>
            <geom name="elbow" type="sphere" size="0.055" rgba="0.6 0.35 0.3 1"/>

            <body name="forearm_roll_link" pos="0 0 0">
              <joint name="forearm_roll" axis="1 0 0"/>
              <geom name="forearm" fromto="0 0 0 0.321 0 0" size="0.04"/>

              <body name="wrist_flex_link" pos="0.321 0 0">
                <joint name="wrist_flex" axis="0 1 0" range="-2.1 0.1"/>
                <geom name="wrist" type="sphere" size="0.04" rgba="0.6 0.35 0.3 1"/>

                <body name="wrist_roll_link" pos="0 0 0">
                  <joint name="wrist_roll" axis="1 0 0"/>
                  <geom name="hand" fromto="0 0 0 0.14 0 0" size="0.025"/>
                  <geom name="finger_left" fromto="0.1 0.02 0 0.16828 0.01 0" size="0.01"/>
                  <geom name="finger_right" fromto="0.1 -0.02 0 0.16828 -0.01 0" size="0.01"/>
                  <site name="fingertip" pos="0.16828 0 0" size="0.015" rgba="0 0.8 0.6 1"/>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>
    </body>

    <body name="goal" pos="0 0.25 0">
      <joint name="goal_x" type="slide" axis="1 0 0" ref="0" damping="0" armature="0"/>
      <joint name="goal_y" type="slide" axis="0 1 0" ref="0.25" damping="0" armature="0"/>
      <joint name="goal_z" type="slide" axis="0 0 1" ref="0" damping="0" armature="0"/>
      <geom name="goal" type="sphere" size="0.025" rgba="0.9 0.2 0.2 1"/>
      <site name="goal" pos="0 0 0" size="0.005" rgba="0.9 0.2 0.2 1"/>
    </body>
  </worldbody>

  <actuator>
    <motor name="shoulder_pan" joint="shoulder_pan"/>
    <motor name="shoulder_lift" joint="shoulder_lift"/>
    <motor name="upper_arm_roll" joint="upper_arm_roll"/>
    <motor name="elbow_flex" joint="elbow_flex"/>
    <motor name="forearm_roll" joint="forearm_roll"/>
    <motor name="wrist_flex" joint="wrist_flex"/>
    <motor name="wrist_roll" joint="wrist_roll"/>
  </actuator>
</mujoco>
