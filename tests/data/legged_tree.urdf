<?xml version="1.0"?>
<!-- A hand-written test robot for comorph import-urdf: a torso with a fixed-on sensor head (merged),
     a revolute arm on that head, two legs whose joint origins are rotated, skewed axes, explicit
     inertias with rotated inertial frames and full tensors, a fixed foot on each shin (merged),
     and a continuous joint (a tail). Not a real robot; every number is arbitrary but physical. -->
<robot name="legged_tree">
  <link name="torso">
    <inertial>
      <origin xyz="0.01 -0.005 0.02" rpy="0.1 -0.2 0.3"/>
      <mass value="4.0"/>
      <inertia ixx="0.05" ixy="0.002" ixz="-0.001" iyy="0.08" iyz="0.003" izz="0.1"/>
    </inertial>
  </link>
  <link name="head">
    <inertial>
      <origin xyz="0.02 0.0 0.03" rpy="0 0.4 0"/>
      <mass value="0.5"/>
      <inertia ixx="0.001" ixy="0.0001" ixz="0.0" iyy="0.0012" iyz="-0.0001" izz="0.0009"/>
    </inertial>
  </link>
  <joint name="neck" type="fixed">
    <parent link="torso"/>
    <child link="head"/>
    <origin xyz="0.2 0.0 0.08" rpy="0.0 0.3 0.5"/>
  </joint>
  <link name="antenna">
    <inertial>
      <origin xyz="0.0 0.0 0.05" rpy="0 0 0"/>
      <mass value="0.1"/>
      <inertia ixx="0.0001" ixy="0" ixz="0" iyy="0.0001" iyz="0" izz="0.00002"/>
    </inertial>
  </link>
  <joint name="antenna_joint" type="revolute">
    <parent link="head"/>
    <child link="antenna"/>
    <origin xyz="0.03 0.01 0.04" rpy="0.2 0 -0.1"/>
    <axis xyz="0 1 0.2"/>
    <limit lower="-1.0" upper="1.2" effort="1" velocity="1"/>
  </joint>

  <link name="left_thigh">
    <inertial>
      <origin xyz="0.0 0.01 -0.12" rpy="0.05 0 0"/>
      <mass value="1.2"/>
      <inertia ixx="0.012" ixy="0.0002" ixz="0.0004" iyy="0.011" iyz="-0.0003" izz="0.002"/>
    </inertial>
  </link>
  <joint name="left_hip" type="revolute">
    <parent link="torso"/>
    <child link="left_thigh"/>
    <origin xyz="-0.05 0.12 -0.03" rpy="0.3 -0.1 0.2"/>
    <axis xyz="0.1 1 0"/>
    <limit lower="-2.0" upper="2.0" effort="50" velocity="5"/>
  </joint>
  <link name="left_shin">
    <inertial>
      <origin xyz="0.005 0 -0.11" rpy="0 0 0.2"/>
      <mass value="0.8"/>
      <inertia ixx="0.008" ixy="-0.0001" ixz="0.0002" iyy="0.0079" iyz="0.0001" izz="0.0009"/>
    </inertial>
  </link>
  <joint name="left_knee" type="revolute">
    <parent link="left_thigh"/>
    <child link="left_shin"/>
    <origin xyz="0.0 0.0 -0.25" rpy="0.0 0.2 0.0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.5" upper="0.1" effort="50" velocity="5"/>
  </joint>
  <link name="left_foot">
    <inertial>
      <origin xyz="0.02 0 -0.01" rpy="0 0 0"/>
      <mass value="0.2"/>
      <inertia ixx="0.0002" ixy="0" ixz="0.00001" iyy="0.0003" iyz="0" izz="0.0002"/>
    </inertial>
  </link>
  <joint name="left_ankle" type="fixed">
    <parent link="left_shin"/>
    <child link="left_foot"/>
    <origin xyz="0.0 0.0 -0.24" rpy="0.1 0 0.3"/>
  </joint>

  <link name="right_thigh">
    <inertial>
      <origin xyz="0.0 -0.01 -0.12" rpy="-0.05 0 0"/>
      <mass value="1.2"/>
      <inertia ixx="0.012" ixy="-0.0002" ixz="0.0004" iyy="0.011" iyz="0.0003" izz="0.002"/>
    </inertial>
  </link>
  <joint name="right_hip" type="revolute">
    <parent link="torso"/>
    <child link="right_thigh"/>
    <origin xyz="-0.05 -0.12 -0.03" rpy="-0.3 -0.1 -0.2"/>
    <axis xyz="-0.1 1 0"/>
    <limit lower="-2.0" upper="2.0" effort="50" velocity="5"/>
  </joint>
  <link name="right_shin">
    <inertial>
      <origin xyz="0.005 0 -0.11" rpy="0 0 -0.2"/>
      <mass value="0.8"/>
      <inertia ixx="0.008" ixy="0.0001" ixz="0.0002" iyy="0.0079" iyz="-0.0001" izz="0.0009"/>
    </inertial>
  </link>
  <joint name="right_knee" type="revolute">
    <parent link="right_thigh"/>
    <child link="right_shin"/>
    <origin xyz="0.0 0.0 -0.25" rpy="0.0 0.2 0.0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.5" upper="0.1" effort="50" velocity="5"/>
  </joint>

  <link name="tail">
    <inertial>
      <origin xyz="-0.08 0 0" rpy="0 0 0"/>
      <mass value="0.3"/>
      <inertia ixx="0.0001" ixy="0" ixz="0" iyy="0.0007" iyz="0" izz="0.0007"/>
    </inertial>
  </link>
  <joint name="tail_spin" type="continuous">
    <parent link="torso"/>
    <child link="tail"/>
    <origin xyz="-0.2 0 0.05" rpy="0 -0.6 3.0"/>
    <axis xyz="1 0 0"/>
  </joint>
</robot>
