<?xml version="1.0"?>
<!-- A client spacecraft for configs/capture.toml: a 1.5 m bus, two solar-panel stubs and a grasp
     handle. Used as an [[environment]] body (its <collision> geometry; fixed in the inertial
     frame). The frame `handle` is the grasp pose: 12 cm out from the handle bar on the
     servicer's side, its z axis the approach direction, pointing into the client (the way the
     gripper moves onto the bar: an end-effector frame whose z axis points out of the gripper
     ends in this frame facing the bar). robots/README.md describes it. -->
<robot name="client">
  <material name="gold"><color rgba="0.85 0.65 0.25 1"/></material>
  <material name="panel"><color rgba="0.15 0.2 0.55 1"/></material>
  <material name="steel"><color rgba="0.75 0.75 0.78 1"/></material>
  <link name="bus">
    <visual><geometry><box size="1.5 1.5 1.5"/></geometry><material name="gold"/></visual>
    <collision><geometry><box size="1.5 1.5 1.5"/></geometry></collision>
  </link>
  <link name="panel_left">
    <visual><geometry><box size="0.8 0.6 0.03"/></geometry><material name="panel"/></visual>
    <collision><geometry><box size="0.8 0.6 0.03"/></geometry></collision>
  </link>
  <joint name="panel_left_joint" type="fixed">
    <parent link="bus"/><child link="panel_left"/>
    <origin xyz="-1.15 0 0" rpy="0 0 0"/>
  </joint>
  <link name="panel_right">
    <visual><geometry><box size="0.8 0.6 0.03"/></geometry><material name="panel"/></visual>
    <collision><geometry><box size="0.8 0.6 0.03"/></geometry></collision>
  </link>
  <joint name="panel_right_joint" type="fixed">
    <parent link="bus"/><child link="panel_right"/>
    <origin xyz="1.15 0 0" rpy="0 0 0"/>
  </joint>
  <!-- the grasp bar: 24 cm along x, 10 cm off the -y face -->
  <link name="handle_bar">
    <visual><geometry><box size="0.24 0.04 0.04"/></geometry><material name="steel"/></visual>
    <collision><geometry><box size="0.24 0.04 0.04"/></geometry></collision>
  </link>
  <joint name="handle_bar_joint" type="fixed">
    <parent link="bus"/><child link="handle_bar"/>
    <origin xyz="0 -0.85 0" rpy="0 0 0"/>
  </joint>
  <!-- the grasp frame: z = +y of the bus (into the client, toward the bar), x along the bar -->
  <link name="handle"/>
  <joint name="handle_joint" type="fixed">
    <parent link="handle_bar"/><child link="handle"/>
    <origin xyz="0 -0.14 0" rpy="-1.5707963267948966 0 0"/>
  </joint>
</robot>
