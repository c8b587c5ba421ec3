<!--
  bivla OpenManipulator-X (one arm, primitive geoms).

  Body frames, joint axes/ranges, link inertials, joint friction/armature and motor limits are
  the numbers of the ROBOTIS reference model (see README.md). Geometry is the project's own:
  capsules/boxes for the links, boxes for the palm and finger pads. Only the palm and the two
  finger pads collide (contype 2, conaffinity 1: they touch the ball and the table, not each
  other). Actuators are torque/force motors (gear 1) with ctrlrange at the motor saturation; the
  Python motor model (services/simulator/motor.py) maps current to ctrl.
-->
<mujoco model="open_manipulator_x">
  <compiler angle="radian" autolimits="true"/>

  <option timestep="0.001" cone="elliptic" impratio="10" integrator="implicitfast"/>

  <default>
    <default class="omx">
      <geom contype="0" conaffinity="0" group="2" density="0" material="omx_dark"/>
      <!-- XM430-W350-T: joints 1-4 -->
      <default class="XM430">
        <joint frictionloss="0.1" armature="0.1"/>
        <motor gear="1" ctrlrange="-4.1 4.1"/>
      </default>
      <!-- XL430-W250-T driving the finger slide -->
      <default class="XL430">
        <joint type="slide" frictionloss="0.1" armature="0.1" range="-0.01 0.019"/>
        <motor gear="1" ctrlrange="-1.5 1.5"/>
      </default>
      <default class="contact">
        <geom contype="2" conaffinity="1" condim="4" friction="1 0.005 0.0001"
              solref="0.005 1" solimp="0.95 0.99 0.001" material="omx_pad"/>
      </default>
    </default>
  </default>

  <asset>
    <material name="omx_dark" rgba="0.15 0.15 0.17 1"/>
    <material name="omx_light" rgba="0.75 0.75 0.78 1"/>
    <material name="omx_pad" rgba="0.25 0.25 0.3 1"/>
  </asset>

  <worldbody>
    <body name="link1" childclass="omx">
      <geom name="base" type="box" pos="0.012 0 0.0085" size="0.03 0.025 0.0085" material="omx_light"/>
      <body name="link2" pos="0.012 0 0.017">
        <inertial pos="-0.000301849 0.000540437 0.0474335" quat="0.999915 0.000960074 0.0122201 -0.00449872"
                  mass="0.0984068" diaginertia="3.4553e-05 3.26892e-05 1.88409e-05"/>
        <joint name="joint1" class="XM430" axis="0 0 1" range="-3.14159 3.14159"/>
        <geom type="cylinder" pos="0 0 0.03" size="0.017 0.03"/>
        <body name="link3" pos="0 0 0.0595">
          <inertial pos="0.0103084 0.000377434 0.101702" quat="0.71133 0.0466763 0.0513691 0.699423"
                    mass="0.138509" diaginertia="0.000342915 0.000335932 5.49578e-05"/>
          <joint name="joint2" class="XM430" axis="0 1 0" range="-1.5 1.5"/>
          <geom type="capsule" fromto="0 0 0 0.024 0 0.128" size="0.014" material="omx_light"/>
          <body name="link4" pos="0.024 0 0.128">
            <inertial pos="0.0909096 0.000389298 0.000224133" quat="-0.00162881 0.706672 0.0026348 0.707535"
                      mass="0.132746" diaginertia="0.000251551 0.000242311 3.06462e-05"/>
            <joint name="joint3" class="XM430" axis="0 1 0" range="-1.5 1.4"/>
            <geom type="capsule" fromto="0 0 0 0.124 0 0" size="0.013" material="omx_light"/>
            <body name="link5" pos="0.124 0 0">
              <inertial pos="0.0442068 3.684e-07 0.00891422" quat="0.479052 0.479052 -0.520105 0.520105"
                        mass="0.143276" diaginertia="9.3211e-05 8.07871e-05 7.59805e-05"/>
              <joint name="joint4" class="XM430" axis="0 1 0" range="-1.7 1.97"/>
              <geom type="box" pos="0.035 0 0" size="0.035 0.018 0.016"/>
              <geom name="palm" class="contact" type="box" pos="0.074 0 0" size="0.007 0.03 0.012"/>
              <site name="tcp" pos="0.126 0 0" size="0.004" rgba="1 0 0 0" group="4"/>
              <camera name="gripper" pos="0.045 0 0.04" xyaxes="0 -1 0 0.38 0 0.925" fovy="80"/>
              <body name="gripper_left" pos="0.0817 0.021 0">
                <inertial pos="0 0 0" mass="0.001" diaginertia="1e-06 1e-06 1e-06"/>
                <joint name="gripper" class="XL430" axis="0 1 0"/>
                <geom name="pad_left" class="contact" type="box" pos="0.029 -0.008 0" size="0.029 0.003 0.011"/>
              </body>
              <body name="gripper_right" pos="0.0817 -0.021 0">
                <inertial pos="0 0 0" mass="0.001" diaginertia="1e-06 1e-06 1e-06"/>
                <joint name="gripper_mimic" class="XL430" axis="0 -1 0"/>
                <geom name="pad_right" class="contact" type="box" pos="0.029 0.008 0" size="0.029 0.003 0.011"/>
              </body>
            </body>
          </body>
        </body>
      </body>
    </body>
  </worldbody>

  <contact>
    <exclude body1="link1" body2="link2"/>
    <exclude body1="link5" body2="gripper_left"/>
    <exclude body1="link5" body2="gripper_right"/>
    <exclude body1="gripper_left" body2="gripper_right"/>
  </contact>

  <equality>
    <joint name="gripper_mimic" joint1="gripper_mimic" joint2="gripper" polycoef="0 1 0 0 0"
           solref="0.005 1"/>
  </equality>

  <actuator>
    <motor name="joint1" class="XM430" joint="joint1"/>
    <motor name="joint2" class="XM430" joint="joint2"/>
    <motor name="joint3" class="XM430" joint="joint3"/>
    <motor name="joint4" class="XM430" joint="joint4"/>
    <motor name="gripper" class="XL430" joint="gripper"/>
  </actuator>
</mujoco>
