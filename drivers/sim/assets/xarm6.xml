<!-- UFACTORY xArm6 with a simplified two-finger gripper, written from the URDF joint origins in docs/design.md.
     Bodies follow the URDF frames exactly (each joint axis is the local z); geometry is capsules and boxes so
     that CPU rendering stays fast. Position servos with armature; gravity is compensated in the bodies
     (gravcomp) the way the controller does, so the servo gains only track. -->
<mujoco model="xarm6">
  <compiler angle="radian" autolimits="true"/>

  <default>
    <default class="xarm">
      <joint axis="0 0 1" damping="2" armature="0.1"/>
      <geom type="capsule" contype="2" conaffinity="5" condim="3" rgba="0.92 0.92 0.94 1" group="2"/>
      <position kp="3000" dampratio="1" forcerange="-60 60"/>
      <default class="wrist">
        <joint armature="0.05" damping="1"/>
        <position kp="800" forcerange="-25 25"/>
      </default>
      <default class="finger">
        <joint type="slide" range="0 0.0425" damping="5" armature="0.01"/>
        <geom type="box" rgba="0.25 0.25 0.28 1"/>
        <default class="pad">
          <geom type="box" friction="1.5 0.01 0.0005" condim="4" solref="0.01 1" rgba="0.1 0.1 0.1 1"/>
        </default>
      </default>
    </default>
  </default>

  <worldbody>
    <body name="link_base" childclass="xarm">
      <geom type="cylinder" size="0.065 0.06" pos="0 0 0.06" contype="0" conaffinity="0" mass="2.5"/>
      <body name="link1" pos="0 0 0.267" gravcomp="1">
        <joint name="joint1" range="-6.28319 6.28319"/>
        <geom fromto="0 0 -0.14 0 0 0" size="0.055" mass="2.2"/>
        <body name="link2" quat="0.7071068 -0.7071068 0 0" gravcomp="1">
          <joint name="joint2" range="-2.05949 2.0944"/>
          <geom fromto="0 0 0 0.0535 -0.2845 0" size="0.048" mass="2.6"/>
          <body name="link3" pos="0.0535 -0.2845 0" gravcomp="1">
            <joint name="joint3" range="-3.92699 0.191986"/>
            <geom fromto="0 0 0 0.0775 0.3425 0" size="0.042" mass="2.1"/>
            <body name="link4" pos="0.0775 0.3425 0" quat="0.7071068 -0.7071068 0 0" gravcomp="1">
              <joint name="joint4" class="wrist" range="-6.28319 6.28319"/>
              <geom fromto="0 0 -0.06 0 0 0.03" size="0.04" mass="1.6"/>
              <body name="link5" quat="0.7071068 0.7071068 0 0" gravcomp="1">
                <joint name="joint5" class="wrist" range="-1.69297 3.14159"/>
                <geom fromto="0 0 0 0.076 0.097 0" size="0.036" mass="1.3"/>
                <body name="link6" pos="0.076 0.097 0" quat="0.7071068 -0.7071068 0 0" gravcomp="1">
                  <joint name="joint6" class="wrist" range="-6.28319 6.28319"/>
                  <site name="flange" size="0.005" group="4"/>
                  <site name="tcp" pos="0 0 0.172" size="0.005" group="4"/>
                  <geom type="cylinder" size="0.04 0.01" pos="0 0 0.0" mass="0.2"/>
                  <geom name="gripper_housing" type="box" size="0.03 0.045 0.045" pos="0 0 0.055" mass="0.7"/>
                  <!-- Eye-in-hand RGB-D camera: in the tcp frame the OpenCV optical frame is at (0.07, 0, -0.11) m
                       with the tcp's orientation; MuJoCo cameras look along -z, hence the 180 deg turn about x. -->
                  <geom name="wrist_cam_mount" type="box" size="0.018 0.02 0.012" pos="0.065 0 0.045"
                        contype="0" conaffinity="0" mass="0.05" rgba="0.15 0.15 0.15 1"/>
                  <camera name="wrist_cam" pos="0.07 0 0.062" quat="0 1 0 0" fovy="50"/>
                  <body name="left_finger" gravcomp="1">
                    <joint name="left_finger" class="finger" axis="0 1 0"/>
                    <geom class="finger" size="0.01 0.004 0.04" pos="0 0.010 0.135" mass="0.04"/>
                    <geom name="left_pad" class="pad" size="0.01 0.003 0.0175" pos="0 0.003 0.1675" mass="0.01"/>
                  </body>
                  <body name="right_finger" gravcomp="1">
                    <joint name="right_finger" class="finger" axis="0 -1 0"/>
                    <geom class="finger" size="0.01 0.004 0.04" pos="0 -0.010 0.135" mass="0.04"/>
                    <geom name="right_pad" class="pad" size="0.01 0.003 0.0175" pos="0 -0.003 0.1675" mass="0.01"/>
                  </body>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>
    </body>
  </worldbody>

  <tendon>
    <!-- Finger opening (m): the sum of both finger slides, 0 closed .. 0.085 open (vendor units 0 .. 850). -->
    <fixed name="grip">
      <joint joint="left_finger" coef="1"/>
      <joint joint="right_finger" coef="1"/>
    </fixed>
  </tendon>

  <equality>
    <joint joint1="left_finger" joint2="right_finger" polycoef="0 1 0 0 0" solref="0.005 1"/>
  </equality>

  <actuator>
    <position name="joint1" class="xarm" joint="joint1" ctrlrange="-6.28319 6.28319"/>
    <position name="joint2" class="xarm" joint="joint2" ctrlrange="-2.05949 2.0944"/>
    <position name="joint3" class="xarm" joint="joint3" ctrlrange="-3.92699 0.191986"/>
    <position name="joint4" class="wrist" joint="joint4" ctrlrange="-6.28319 6.28319"/>
    <position name="joint5" class="wrist" joint="joint5" ctrlrange="-1.69297 3.14159"/>
    <position name="joint6" class="wrist" joint="joint6" ctrlrange="-6.28319 6.28319"/>
    <position name="gripper" tendon="grip" kp="1000" dampratio="1" ctrlrange="0 0.085" forcerange="-30 30"/>
  </actuator>
</mujoco>
