<?xml version="1.0"?>
<!-- GPNet's box gripper (method §1). Base frame = gripper frame, origin at the finger pads'
     mid-height (SIMULATOR centre). X closing axis, Z fingertips -> palm.
     Finger joints are prismatic along X; q = 0 is fully open (inner faces at x = ±0.0425),
     q = 0.0425 is closed.
     Links have lateral friction 1 and no spinning/rolling friction: Bullet multiplies
     lateral coefficients, so an object's own coefficients are the effective ones.
     Fingers weigh 0.5 kg (solid-box inertia): pybullet's iterative solver passes the
     commanded closing force on to the object only if the fingers are not too light
     (measured at 50 iterations on a squeezed box: 0.05 kg fingers deliver ~40 % of it,
     0.5 kg fingers ~100 %). -->
<robot name="gpnet_box_gripper">
  <link name="palm">
    <contact><lateral_friction value="1.0"/><spinning_friction value="0"/><rolling_friction value="0"/></contact>
    <inertial>
      <origin xyz="0 0 0.0691"/>
      <mass value="0.5"/>
      <inertia ixx="0.001" ixy="0" ixz="0" iyy="0.001" iyz="0" izz="0.001"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.0691"/>
      <geometry><box size="0.075 0.075 0.090"/></geometry>
    </visual>
    <collision>
      <origin xyz="0 0 0.0691"/>
      <geometry><box size="0.075 0.075 0.090"/></geometry>
    </collision>
  </link>
  <link name="left_finger">
    <contact><lateral_friction value="1.0"/><spinning_friction value="0"/><rolling_friction value="0"/></contact>
    <inertial>
      <mass value="0.5"/>
      <inertia ixx="0.000116" ixy="0" ixz="0" iyy="0.000134" iyz="0" izz="0.000058"/>
    </inertial>
    <visual><geometry><box size="0.030 0.022 0.048"/></geometry></visual>
    <collision><geometry><box size="0.030 0.022 0.048"/></geometry></collision>
  </link>
  <link name="right_finger">
    <contact><lateral_friction value="1.0"/><spinning_friction value="0"/><rolling_friction value="0"/></contact>
    <inertial>
      <mass value="0.5"/>
      <inertia ixx="0.000116" ixy="0" ixz="0" iyy="0.000134" iyz="0" izz="0.000058"/>
    </inertial>
    <visual><geometry><box size="0.030 0.022 0.048"/></geometry></visual>
    <collision><geometry><box size="0.030 0.022 0.048"/></geometry></collision>
  </link>
  <joint name="left_finger_joint" type="prismatic">
    <parent link="palm"/>
    <child link="left_finger"/>
    <origin xyz="-0.0575 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="0" upper="0.0425" effort="100" velocity="0.5"/>
  </joint>
  <joint name="right_finger_joint" type="prismatic">
    <parent link="palm"/>
    <child link="right_finger"/>
    <origin xyz="0.0575 0 0"/>
    <axis xyz="-1 0 0"/>
    <limit lower="0" upper="0.0425" effort="100" velocity="0.5"/>
  </joint>
</robot>
