<?xml version="1.0"?>
<!-- The floating box gripper of GPNet's public simulator, rebuilt from its documented geometry
     (method §1 and §4; shared/reference/README.md) for gpnet's GPNet-compatible protocol.

     Base frame = the grasp pose (SIMULATOR centre, X closing, Z fingertips -> palm).  The base
     link has no mass, so pybullet makes it static; the gripper is moved by six virtual joints
     (x, y, z prismatic, then yaw, pitch, roll) whose targets come from inverse kinematics of
     the link "grasp_frame" (index 5), exactly as the original drives its gripper.  The palm and
     the finger pads hang below that link; the two finger joints are prismatic towards the
     centre, q = 0.0415 - opening / 2 (inner faces at +-(opening / 2 + 0.001)).

     Link order (= joint index): 0 x, 1 y, 2 z, 3 yaw, 4 pitch, 5 grasp_frame (roll),
     6 palm (fixed), 7 finger +X, 8 finger -X. -->
<robot name="gpnet_original_gripper">
  <link name="world_anchor">
    <inertial><mass value="0"/><inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/></inertial>
  </link>
  <link name="x_stage">
    <inertial><mass value="0.1"/><inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/></inertial>
  </link>
  <link name="y_stage">
    <inertial><mass value="0.1"/><inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/></inertial>
  </link>
  <link name="z_stage">
    <inertial><mass value="0.1"/><inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/></inertial>
  </link>
  <link name="yaw_stage">
    <inertial><mass value="0.1"/><inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/></inertial>
  </link>
  <link name="pitch_stage">
    <inertial><mass value="0.1"/><inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/></inertial>
  </link>
  <link name="grasp_frame">
    <inertial><mass value="0.1"/><inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/></inertial>
  </link>
  <link name="palm">
    <inertial>
      <origin xyz="0 0 0"/>
      <mass value="0.636951"/>
      <inertia ixx="0.000380" ixy="0" ixz="0" iyy="0.001110" iyz="0" izz="0.001171"/>
    </inertial>
    <collision><geometry><box size="0.075 0.075 0.090"/></geometry></collision>
  </link>
  <link name="finger_pos_x">
    <inertial>
      <origin xyz="0 0 0"/>
      <mass value="0.018491"/>
      <inertia ixx="0.000009" ixy="-0.000001" ixz="0" iyy="0.000001" iyz="0" izz="0.000010"/>
    </inertial>
    <collision><geometry><box size="0.030 0.022 0.048"/></geometry></collision>
  </link>
  <link name="finger_neg_x">
    <inertial>
      <origin xyz="0 0 0"/>
      <mass value="0.018491"/>
      <inertia ixx="0.000009" ixy="-0.000001" ixz="0" iyy="0.000001" iyz="0" izz="0.000010"/>
    </inertial>
    <collision><geometry><box size="0.030 0.022 0.048"/></geometry></collision>
  </link>

  <joint name="x_joint" type="prismatic">
    <parent link="world_anchor"/><child link="x_stage"/>
    <axis xyz="1 0 0"/><limit effort="1000.0" lower="-0.5" upper="0.5" velocity="0.2"/>
  </joint>
  <joint name="y_joint" type="prismatic">
    <parent link="x_stage"/><child link="y_stage"/>
    <axis xyz="0 1 0"/><limit effort="1000.0" lower="-0.5" upper="0.5" velocity="0.2"/>
  </joint>
  <joint name="z_joint" type="prismatic">
    <parent link="y_stage"/><child link="z_stage"/>
    <axis xyz="0 0 1"/><limit effort="1000.0" lower="-0.25" upper="1" velocity="0.2"/>
  </joint>
  <joint name="yaw_joint" type="revolute">
    <parent link="z_stage"/><child link="yaw_stage"/>
    <axis xyz="0 0 1"/><limit effort="10000" lower="-31.4" upper="31.4" velocity="3.14"/>
  </joint>
  <joint name="pitch_joint" type="revolute">
    <parent link="yaw_stage"/><child link="pitch_stage"/>
    <axis xyz="0 1 0"/><limit effort="10000" lower="-31.4" upper="31.4" velocity="3.14"/>
  </joint>
  <joint name="roll_joint" type="revolute">
    <parent link="pitch_stage"/><child link="grasp_frame"/>
    <axis xyz="1 0 0"/><limit effort="100000" lower="-31.4" upper="31.4" velocity="3.14"/>
  </joint>
  <joint name="palm_joint" type="fixed">
    <parent link="grasp_frame"/><child link="palm"/>
    <origin xyz="0 0 0.0691"/>
  </joint>
  <joint name="finger_pos_x_joint" type="prismatic">
    <parent link="palm"/><child link="finger_pos_x"/>
    <origin xyz="0.0575 0 -0.0691"/>
    <axis xyz="-1 0 0"/><limit effort="1000" lower="0" upper="0.0415" velocity="3"/>
  </joint>
  <joint name="finger_neg_x_joint" type="prismatic">
    <parent link="palm"/><child link="finger_neg_x"/>
    <origin xyz="-0.0575 0 -0.0691"/>
    <axis xyz="1 0 0"/><limit effort="1000" lower="0" upper="0.0415" velocity="3"/>
  </joint>
</robot>
