<?xml version="1.0"?>
<!-- A Robotiq-2F-85-like parallel jaw made of boxes (the real gripper's 4-bar linkage is
     approximated by fingers sliding parallel to X).  Base frame = gripper frame, origin at
     the pads' mid-height; X closing axis, Z fingertips -> palm.
     Pads 0.008 (X) x 0.022 (Y) x 0.0375 (Z), inner faces at x = +-0.0425 when open; each
     finger also has a 0.010-thick bar outboard of its pad, from the pad's top (z = 0.01875)
     up into the palm (z = 0.060); palm 0.125 x 0.065 x 0.080 centred at z = 0.100.
     Finger joints: prismatic, q = 0 fully open, q = 0.0425 closed (opening = 0.085 - q_l - q_r).
     Links have lateral friction 1 and no spinning/rolling friction: Bullet multiplies
     lateral coefficients, so an object's own coefficients are the effective ones.
     Fingers weigh 1 kg (far more than the real ones; the gripper is carried kinematically,
     so its mass does not matter otherwise): pybullet's iterative solver passes the commanded
     closing force on to the object only if the fingers are not too light (0.5 kg fingers
     deliver ~70 % of this gripper's 120 N at 50 iterations, 1 kg ones ~90 %; see gpnet_box). -->
<robot name="robotiq_2f85_box_gripper">
  <link name="palm">
    <contact><lateral_friction value="1.0"/><spinning_friction value="0"/><rolling_friction value="0"/></contact>
    <inertial>
      <origin xyz="0 0 0.100"/>
      <mass value="0.9"/>
      <inertia ixx="0.0008" ixy="0" ixz="0" iyy="0.0014" iyz="0" izz="0.0012"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.100"/>
      <geometry><box size="0.125 0.065 0.080"/></geometry>
    </visual>
    <collision>
      <origin xyz="0 0 0.100"/>
      <geometry><box size="0.125 0.065 0.080"/></geometry>
    </collision>
  </link>
  <!-- left finger (the -X side); link frame at the pad centre -->
  <link name="left_finger">
    <contact><lateral_friction value="1.0"/><spinning_friction value="0"/><rolling_friction value="0"/></contact>
    <inertial>
      <origin xyz="-0.003 0 0.015"/>
      <mass value="1.0"/>
      <inertia ixx="0.00034" ixy="0" ixz="0" iyy="0.00034" iyz="0" izz="0.000074"/>
    </inertial>
    <visual><geometry><box size="0.008 0.022 0.0375"/></geometry></visual>
    <collision><geometry><box size="0.008 0.022 0.0375"/></geometry></collision>
    <visual>
      <origin xyz="-0.009 0 0.039375"/>
      <geometry><box size="0.010 0.022 0.04125"/></geometry>
    </visual>
    <collision>
      <origin xyz="-0.009 0 0.039375"/>
      <geometry><box size="0.010 0.022 0.04125"/></geometry>
    </collision>
  </link>
  <link name="right_finger">
    <contact><lateral_friction value="1.0"/><spinning_friction value="0"/><rolling_friction value="0"/></contact>
    <inertial>
      <origin xyz="0.003 0 0.015"/>
      <mass value="1.0"/>
      <inertia ixx="0.00034" ixy="0" ixz="0" iyy="0.00034" iyz="0" izz="0.000074"/>
    </inertial>
    <visual><geometry><box size="0.008 0.022 0.0375"/></geometry></visual>
    <collision><geometry><box size="0.008 0.022 0.0375"/></geometry></collision>
    <visual>
      <origin xyz="0.009 0 0.039375"/>
      <geometry><box size="0.010 0.022 0.04125"/></geometry>
    </visual>
    <collision>
      <origin xyz="0.009 0 0.039375"/>
      <geometry><box size="0.010 0.022 0.04125"/></geometry>
    </collision>
  </link>
  <joint name="left_finger_joint" type="prismatic">
    <parent link="palm"/>
    <child link="left_finger"/>
    <origin xyz="-0.0465 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="0" upper="0.0425" effort="235" velocity="0.15"/>
  </joint>
  <joint name="right_finger_joint" type="prismatic">
    <parent link="palm"/>
    <child link="right_finger"/>
    <origin xyz="0.0465 0 0"/>
    <axis xyz="-1 0 0"/>
    <limit lower="0" upper="0.0425" effort="235" velocity="0.15"/>
  </joint>
</robot>
