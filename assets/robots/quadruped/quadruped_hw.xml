<!-- Quadruped HW: the SIM2SIM TARGET variant of quadruped.xml. Same kinematics, joint names and
     order, actuators and limits; it differs from the training model the way a real Go1-class robot
     differs from its training model. Every difference (training -> this file):
       1. foot spheres radius 0.022 -> 0.025 m (rubber feet larger than modelled); home height
          0.2775 -> 0.2805 m accordingly
       2. calf collision capsules radius 0.013 -> 0.016 m
       3. joint armature 0.01 -> 0.015 kg m^2 (+50 %)
       4. joint damping 0.1 -> 0.3 N m s/rad
       5. joint frictionloss 0.05 -> 0.2 N m (measured Go1 joints show notable friction)
       6. friction of floor and all robot geoms 1.0 -> 0.7 (MuJoCo takes the larger of the pair)
       7. trunk centre of mass (0, 0, 0) -> (0.02, 0.005, 0) m (real COM off the CAD centre)
       8. a 0.5 kg payload body (battery / sensor box) on the back at (-0.03, 0, 0.075) m
          (total mass 12.12 -> 12.62 kg)
     Foot sites stay r 0.03, larger than the r 0.025 feet, so touch sensors still count foot contacts.
     Written standalone (no includes) so it reads whole. -->
<mujoco model="quadruped_hw">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.005" integrator="implicitfast" iterations="4" ls_iterations="8">
    <flag eulerdamp="disable"/>
  </option>

  <default>
    <joint damping="0.3" armature="0.015" frictionloss="0.2"/>
    <geom contype="0" conaffinity="0" density="0" condim="3" friction="0.7 0.02 0.01" rgba="0.3 0.35 0.4 1"/>
    <position kp="20" kv="0.5"/>
    <default class="hip">
      <joint axis="1 0 0" range="-0.863 0.863"/>
      <position forcerange="-23.7 23.7"/>
    </default>
    <default class="thigh">
      <joint axis="0 1 0" range="-0.686 4.501"/>
      <geom type="capsule" size="0.02" contype="1" rgba="0.25 0.25 0.3 1"/>
      <position forcerange="-23.7 23.7"/>
    </default>
    <default class="calf">
      <joint axis="0 1 0" range="-2.818 -0.888"/>
      <geom type="capsule" size="0.016" contype="1"/>
      <position forcerange="-35.55 35.55"/>
    </default>
    <default class="foot">
      <geom type="sphere" size="0.025" contype="1" rgba="0.1 0.1 0.1 1"/>
    </default>
    <default class="visual">
      <geom contype="0" conaffinity="0" rgba="0.2 0.2 0.2 1"/>
    </default>
  </default>

  <worldbody>
    <light name="light" pos="0 0 3" dir="0 0 -1" directional="true"/>
    <geom name="floor" type="plane" size="0 0 0.05" contype="0" conaffinity="1" rgba="0.8 0.8 0.8 1"/>
    <body name="trunk" pos="0 0 0.2805">
      <freejoint name="root"/>
      <inertial pos="0.02 0.005 0" mass="5.2" diaginertia="0.0088 0.068 0.066"/>
      <site name="imu" pos="0 0 0"/>
      <geom name="trunk" type="box" size="0.19 0.045 0.055" contype="1" rgba="0.9 0.5 0.1 1"/>
      <!-- hw only: a 0.5 kg battery / sensor box on the back (box inertia of 0.16 x 0.08 x 0.036 m). -->
      <body name="payload" pos="-0.03 0 0.075">
        <inertial pos="0 0 0" mass="0.5" diaginertia="0.00032 0.00112 0.00133"/>
        <geom class="visual" type="box" size="0.08 0.04 0.018" rgba="0.2 0.2 0.25 1"/>
      </body>
      <body name="FL_hip" pos="0.1881 0.04675 0">
        <inertial pos="0 0.02 0" mass="0.6" diaginertia="0.00044 0.00064 0.00044"/>
        <joint name="FL_hip_joint" class="hip"/>
        <geom class="visual" type="cylinder" size="0.046 0.025" pos="0 0.03 0" zaxis="0 1 0"/>
        <body name="FL_thigh" pos="0 0.08 0">
          <inertial pos="0 0 -0.03" mass="0.9" diaginertia="0.005 0.005 0.0008"/>
          <joint name="FL_thigh_joint" class="thigh"/>
          <geom name="FL_thigh" class="thigh" fromto="0 0 -0.02 0 0 -0.213"/>
          <body name="FL_calf" pos="0 0 -0.213">
            <inertial pos="0 0 -0.1065" mass="0.17" diaginertia="0.00064 0.00064 0.000015"/>
            <joint name="FL_calf_joint" class="calf"/>
            <geom name="FL_calf" class="calf" fromto="0 0 0 0 0 -0.19"/>
            <body name="FL_foot" pos="0 0 -0.213">
              <inertial pos="0 0 0" mass="0.06" diaginertia="0.000012 0.000012 0.000012"/>
              <geom name="FL_foot" class="foot"/>
              <site name="FL_foot" size="0.03"/>
            </body>
          </body>
        </body>
      </body>
      <body name="FR_hip" pos="0.1881 -0.04675 0">
        <inertial pos="0 -0.02 0" mass="0.6" diaginertia="0.00044 0.00064 0.00044"/>
        <joint name="FR_hip_joint" class="hip"/>
        <geom class="visual" type="cylinder" size="0.046 0.025" pos="0 -0.03 0" zaxis="0 1 0"/>
        <body name="FR_thigh" pos="0 -0.08 0">
          <inertial pos="0 0 -0.03" mass="0.9" diaginertia="0.005 0.005 0.0008"/>
          <joint name="FR_thigh_joint" class="thigh"/>
          <geom name="FR_thigh" class="thigh" fromto="0 0 -0.02 0 0 -0.213"/>
          <body name="FR_calf" pos="0 0 -0.213">
            <inertial pos="0 0 -0.1065" mass="0.17" diaginertia="0.00064 0.00064 0.000015"/>
            <joint name="FR_calf_joint" class="calf"/>
            <geom name="FR_calf" class="calf" fromto="0 0 0 0 0 -0.19"/>
            <body name="FR_foot" pos="0 0 -0.213">
              <inertial pos="0 0 0" mass="0.06" diaginertia="0.000012 0.000012 0.000012"/>
              <geom name="FR_foot" class="foot"/>
              <site name="FR_foot" size="0.03"/>
            </body>
          </body>
        </body>
      </body>
      <body name="RL_hip" pos="-0.1881 0.04675 0">
        <inertial pos="0 0.02 0" mass="0.6" diaginertia="0.00044 0.00064 0.00044"/>
        <joint name="RL_hip_joint" class="hip"/>
        <geom class="visual" type="cylinder" size="0.046 0.025" pos="0 0.03 0" zaxis="0 1 0"/>
        <body name="RL_thigh" pos="0 0.08 0">
          <inertial pos="0 0 -0.03" mass="0.9" diaginertia="0.005 0.005 0.0008"/>
          <joint name="RL_thigh_joint" class="thigh"/>
          <geom name="RL_thigh" class="thigh" fromto="0 0 -0.02 0 0 -0.213"/>
          <body name="RL_calf" pos="0 0 -0.213">
            <inertial pos="0 0 -0.1065" mass="0.17" diaginertia="0.00064 0.00064 0.000015"/>
            <joint name="RL_calf_joint" class="calf"/>
            <geom name="RL_calf" class="calf" fromto="0 0 0 0 0 -0.19"/>
            <body name="RL_foot" pos="0 0 -0.213">
              <inertial pos="0 0 0" mass="0.06" diaginertia="0.000012 0.000012 0.000012"/>
              <geom name="RL_foot" class="foot"/>
              <site name="RL_foot" size="0.03"/>
            </body>
          </body>
        </body>
      </body>
      <body name="RR_hip" pos="-0.1881 -0.04675 0">
        <inertial pos="0 -0.02 0" mass="0.6" diaginertia="0.00044 0.00064 0.00044"/>
        <joint name="RR_hip_joint" class="hip"/>
        <geom class="visual" type="cylinder" size="0.046 0.025" pos="0 -0.03 0" zaxis="0 1 0"/>
        <body name="RR_thigh" pos="0 -0.08 0">
          <inertial pos="0 0 -0.03" mass="0.9" diaginertia="0.005 0.005 0.0008"/>
          <joint name="RR_thigh_joint" class="thigh"/>
          <geom name="RR_thigh" class="thigh" fromto="0 0 -0.02 0 0 -0.213"/>
          <body name="RR_calf" pos="0 0 -0.213">
            <inertial pos="0 0 -0.1065" mass="0.17" diaginertia="0.00064 0.00064 0.000015"/>
            <joint name="RR_calf_joint" class="calf"/>
            <geom name="RR_calf" class="calf" fromto="0 0 0 0 0 -0.19"/>
            <body name="RR_foot" pos="0 0 -0.213">
              <inertial pos="0 0 0" mass="0.06" diaginertia="0.000012 0.000012 0.000012"/>
              <geom name="RR_foot" class="foot"/>
              <site name="RR_foot" size="0.03"/>
            </body>
          </body>
        </body>
      </body>
    </body>
  </worldbody>

  <actuator>
    <position name="FL_hip" joint="FL_hip_joint" class="hip"/>
    <position name="FL_thigh" joint="FL_thigh_joint" class="thigh"/>
    <position name="FL_calf" joint="FL_calf_joint" class="calf"/>
    <position name="FR_hip" joint="FR_hip_joint" class="hip"/>
    <position name="FR_thigh" joint="FR_thigh_joint" class="thigh"/>
    <position name="FR_calf" joint="FR_calf_joint" class="calf"/>
    <position name="RL_hip" joint="RL_hip_joint" class="hip"/>
    <position name="RL_thigh" joint="RL_thigh_joint" class="thigh"/>
    <position name="RL_calf" joint="RL_calf_joint" class="calf"/>
    <position name="RR_hip" joint="RR_hip_joint" class="hip"/>
    <position name="RR_thigh" joint="RR_thigh_joint" class="thigh"/>
    <position name="RR_calf" joint="RR_calf_joint" class="calf"/>
  </actuator>

  <keyframe>
    <key name="home" qpos="0 0 0.2805 1 0 0 0  0.1 0.9 -1.8  -0.1 0.9 -1.8  0.1 0.9 -1.8  -0.1 0.9 -1.8"
         ctrl="0.1 0.9 -1.8  -0.1 0.9 -1.8  0.1 0.9 -1.8  -0.1 0.9 -1.8"/>
  </keyframe>
</mujoco>
