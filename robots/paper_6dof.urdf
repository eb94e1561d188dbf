<?xml version="1.0"?>
<!-- The 6-DoF free-floating space manipulator of the paper (Tables I and II).
     Modified Denavit-Hartenberg (Craig) rows become joint origins:
       origin xyz = (a_{i-1}, -sin(alpha_{i-1}) d_i, cos(alpha_{i-1}) d_i),
       origin rpy = (alpha_{i-1}, 0, theta_offset_i), axis = z.
     See robots/README.md for every choice made where the paper is silent or inconsistent. -->
<robot name="paper_6dof">
  <material name="base_gold"><color rgba="0.85 0.68 0.25 1"/></material>
  <material name="arm_grey"><color rgba="0.75 0.77 0.80 1"/></material>
  <material name="ee_red"><color rgba="0.85 0.15 0.15 1"/></material>
  <!-- Base (l0): 500 kg, inertia about its centre of mass; the link frame is at that centre of mass. -->
  <link name="base">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="500"/>
      <inertia ixx="1166.7" ixy="0" ixz="0" iyy="1166.7" iyz="0" izz="166.7"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><cylinder radius="2" length="4"/></geometry>
      <material name="base_gold"/>
    </visual>
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><cylinder radius="2" length="4"/></geometry>
    </collision>
  </link>
  <joint name="joint1" type="revolute">
    <parent link="base"/>
    <child link="link1"/>
    <origin xyz="0 0 2.2" rpy="0 0 1.5707963267948966"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.14159265359" upper="3.14159265359" velocity="1.0472" effort="100"/>
  </joint>
  <!-- l1: cylinder r = 0.05 m, length 0.2 m, axis along the inertial frame z. -->
  <link name="link1">
    <inertial>
      <origin xyz="0 0 -0.1" rpy="0 0 0"/>
      <mass value="4.239"/>
      <inertia ixx="0.0168" ixy="0" ixz="0" iyy="0.0168" iyz="0" izz="0.0009"/>
    </inertial>
    <visual>
      <origin xyz="0 0 -0.1" rpy="0 0 0"/>
      <geometry><cylinder radius="0.05" length="0.2"/></geometry>
      <material name="arm_grey"/>
    </visual>
    <collision>
      <origin xyz="0 0 -0.1" rpy="0 0 0"/>
      <geometry><cylinder radius="0.05" length="0.2"/></geometry>
    </collision>
  </link>
  <joint name="joint2" type="revolute">
    <parent link="link1"/>
    <child link="link2"/>
    <origin xyz="0 0 0" rpy="-1.5707963267948966 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.14159265359" upper="3.14159265359" velocity="1.0472" effort="100"/>
  </joint>
  <!-- l2: cylinder r = 0.05 m, length 0.3 m, axis along the inertial frame z. -->
  <link name="link2">
    <inertial>
      <origin xyz="0 -0.15 0" rpy="1.5707963267948966 0 0"/>
      <mass value="6.3585"/>
      <inertia ixx="0.0517" ixy="0" ixz="0" iyy="0.0517" iyz="0" izz="0.0013"/>
    </inertial>
    <visual>
      <origin xyz="0 -0.15 0" rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.05" length="0.3"/></geometry>
      <material name="arm_grey"/>
    </visual>
    <collision>
      <origin xyz="0 -0.15 0" rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.05" length="0.3"/></geometry>
    </collision>
  </link>
  <joint name="joint3" type="revolute">
    <parent link="link2"/>
    <child link="link3"/>
    <origin xyz="0 -1.3 0" rpy="1.5707963267948966 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.14159265359" upper="3.14159265359" velocity="1.0472" effort="100"/>
  </joint>
  <!-- l3: cylinder r = 0.05 m, length 1.0 m, axis along the inertial frame z. -->
  <link name="link3">
    <inertial>
      <origin xyz="0 0 -0.5" rpy="0 0 0"/>
      <mass value="21.195"/>
      <inertia ixx="1.7804" ixy="0" ixz="0" iyy="1.7804" iyz="0" izz="0.0044"/>
    </inertial>
    <visual>
      <origin xyz="0 0 -0.5" rpy="0 0 0"/>
      <geometry><cylinder radius="0.05" length="1.0"/></geometry>
      <material name="arm_grey"/>
    </visual>
    <collision>
      <origin xyz="0 0 -0.5" rpy="0 0 0"/>
      <geometry><cylinder radius="0.05" length="1.0"/></geometry>
    </collision>
  </link>
  <joint name="joint4" type="revolute">
    <parent link="link3"/>
    <child link="link4"/>
    <origin xyz="0 0 0" rpy="-1.5707963267948966 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.14159265359" upper="3.14159265359" velocity="1.0472" effort="100"/>
  </joint>
  <!-- l4: cylinder r = 0.05 m, length 1.0 m, axis along the inertial frame z. -->
  <link name="link4">
    <inertial>
      <origin xyz="0.5 0 0" rpy="0 1.5707963267948966 0"/>
      <mass value="21.195"/>
      <inertia ixx="1.7804" ixy="0" ixz="0" iyy="1.7804" iyz="0" izz="0.0044"/>
    </inertial>
    <visual>
      <origin xyz="0.5 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.05" length="1.0"/></geometry>
      <material name="arm_grey"/>
    </visual>
    <collision>
      <origin xyz="0.5 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.05" length="1.0"/></geometry>
    </collision>
  </link>
  <joint name="joint5" type="revolute">
    <parent link="link4"/>
    <child link="link5"/>
    <origin xyz="1 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.14159265359" upper="3.14159265359" velocity="1.0472" effort="100"/>
  </joint>
  <!-- l5: cylinder r = 0.05 m, length 0.3 m, axis along the inertial frame z. -->
  <link name="link5">
    <inertial>
      <origin xyz="0 0.15 0" rpy="1.5707963267948966 0 0"/>
      <mass value="6.3585"/>
      <inertia ixx="0.0517" ixy="0" ixz="0" iyy="0.0517" iyz="0" izz="0.0013"/>
    </inertial>
    <visual>
      <origin xyz="0 0.15 0" rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.05" length="0.3"/></geometry>
      <material name="arm_grey"/>
    </visual>
    <collision>
      <origin xyz="0 0.15 0" rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.05" length="0.3"/></geometry>
    </collision>
  </link>
  <joint name="joint6" type="revolute">
    <parent link="link5"/>
    <child link="link6"/>
    <origin xyz="0 0 0" rpy="-1.5707963267948966 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.14159265359" upper="3.14159265359" velocity="1.0472" effort="100"/>
  </joint>
  <!-- l6: cylinder r = 0.05 m, length 0.2 m, axis along the inertial frame z. -->
  <link name="link6">
    <inertial>
      <origin xyz="0 0 0.4" rpy="0 0 0"/>
      <mass value="4.239"/>
      <inertia ixx="0.0168" ixy="0" ixz="0" iyy="0.0168" iyz="0" izz="0.0009"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.4" rpy="0 0 0"/>
      <geometry><cylinder radius="0.05" length="0.2"/></geometry>
      <material name="arm_grey"/>
    </visual>
    <collision>
      <origin xyz="0 0 0.4" rpy="0 0 0"/>
      <geometry><cylinder radius="0.05" length="0.2"/></geometry>
    </collision>
  </link>
  <!-- End effector: l5 + l6 = 0.5 m past joint 6 along its axis (Table II, row e). -->
  <joint name="end_effector_joint" type="fixed">
    <parent link="link6"/>
    <child link="end_effector"/>
    <origin xyz="0 0 0.5" rpy="0 0 0"/>
  </joint>
  <link name="end_effector">
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.06"/></geometry>
      <material name="ee_red"/>
    </visual>
  </link>
</robot>
