<!-- TinyQuad: a small 8-joint quadruped written for legged_rl's CI and quickstart.
     Each leg has a hip pitch and a knee joint; only the feet and the torso touch the ground,
     so contacts stay cheap. About 2.3 kg, standing base height ~0.20 m. -->
<mujoco model="tiny_quad">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.005" integrator="implicitfast" iterations="4" ls_iterations="8">
    <flag eulerdamp="disable"/>
  </option>

  <default>
    <joint damping="0.05" armature="0.005" frictionloss="0.01"/>
    <geom contype="0" conaffinity="0" density="0" rgba="0.3 0.35 0.4 1"/>
    <position kp="20" kv="0.5" forcerange="-4 4"/>
    <default class="hip">
      <joint axis="0 1 0" range="-1.6 1.6"/>
    </default>
    <default class="knee">
      <joint axis="0 1 0" range="-2.6 -0.2"/>
    </default>
    <default class="foot">
      <geom type="sphere" size="0.018" contype="1" conaffinity="0" condim="3" friction="1.0 0.02 0.01"
            rgba="0.1 0.1 0.1 1" mass="0.02"/>
    </default>
    <default class="link">
      <geom type="capsule" size="0.012" mass="0.12"/>
    </default>
  </default>

  <worldbody>
    <light pos="0 0 3" dir="0 0 -1" directional="true"/>
    <geom name="floor" type="plane" size="0 0 0.05" contype="0" conaffinity="1" condim="3"
          friction="1.0 0.02 0.01" rgba="0.8 0.8 0.8 1"/>
    <body name="base" pos="0 0 0.22">
      <freejoint name="root"/>
      <site name="imu" pos="0 0 0"/>
      <geom name="torso" type="box" size="0.14 0.07 0.03" mass="1.5" contype="1" conaffinity="0"
            rgba="0.9 0.5 0.1 1"/>
      <body name="FL_thigh" pos="0.12 0.09 0">
        <joint name="FL_hip" class="hip"/>
        <geom class="link" fromto="0 0 0 0 0 -0.11"/>
        <body name="FL_calf" pos="0 0 -0.11">
          <joint name="FL_knee" class="knee"/>
          <geom class="link" fromto="0 0 0 0 0 -0.11"/>
          <geom name="FL_foot" class="foot" pos="0 0 -0.11"/>
          <site name="FL_foot" pos="0 0 -0.11" size="0.02"/>
        </body>
      </body>
      <body name="FR_thigh" pos="0.12 -0.09 0">
        <joint name="FR_hip" class="hip"/>
        <geom class="link" fromto="0 0 0 0 0 -0.11"/>
        <body name="FR_calf" pos="0 0 -0.11">
          <joint name="FR_knee" class="knee"/>
          <geom class="link" fromto="0 0 0 0 0 -0.11"/>
          <geom name="FR_foot" class="foot" pos="0 0 -0.11"/>
          <site name="FR_foot" pos="0 0 -0.11" size="0.02"/>
        </body>
      </body>
      <body name="RL_thigh" pos="-0.12 0.09 0">
        <joint name="RL_hip" class="hip"/>
        <geom class="link" fromto="0 0 0 0 0 -0.11"/>
        <body name="RL_calf" pos="0 0 -0.11">
          <joint name="RL_knee" class="knee"/>
          <geom class="link" fromto="0 0 0 0 0 -0.11"/>
          <geom name="RL_foot" class="foot" pos="0 0 -0.11"/>
          <site name="RL_foot" pos="0 0 -0.11" size="0.02"/>
        </body>
      </body>
      <body name="RR_thigh" pos="-0.12 -0.09 0">
        <joint name="RR_hip" class="hip"/>
        <geom class="link" fromto="0 0 0 0 0 -0.11"/>
        <body name="RR_calf" pos="0 0 -0.11">
          <joint name="RR_knee" class="knee"/>
          <geom class="link" fromto="0 0 0 0 0 -0.11"/>
          <geom name="RR_foot" class="foot" pos="0 0 -0.11"/>
          <site name="RR_foot" pos="0 0 -0.11" size="0.02"/>
        </body>
      </body>
    </body>
  </worldbody>

  <actuator>
    <position name="FL_hip" joint="FL_hip"/>
    <position name="FL_knee" joint="FL_knee"/>
    <position name="FR_hip" joint="FR_hip"/>
    <position name="FR_knee" joint="FR_knee"/>
    <position name="RL_hip" joint="RL_hip"/>
    <position name="RL_knee" joint="RL_knee"/>
    <position name="RR_hip" joint="RR_hip"/>
    <position name="RR_knee" joint="RR_knee"/>
  </actuator>

  <keyframe>
    <key name="home" qpos="0 0 0.2 1 0 0 0  0.6 -1.2 0.6 -1.2 0.6 -1.2 0.6 -1.2"
         ctrl="0.6 -1.2 0.6 -1.2 0.6 -1.2 0.6 -1.2"/>
  </keyframe>
</mujoco>
