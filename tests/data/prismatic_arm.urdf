<?xml version="1.0"?>
<!-- A test arm mixing revolute and prismatic joints: a turntable, a lift sliding along a skewed axis
     under a rotated origin, a shoulder, a forearm telescoping along its own -z (the URDF's link
     frames hang down), a wrist, and a flange fixed at the hand's tip. Not a real robot; every number
     is arbitrary but physical. -->
<robot name="prismatic_arm">
  <link name="base_link">
    <inertial><origin xyz="0 0 0.02"/><mass value="3.0"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.015"/></inertial>
  </link>
  <link name="turntable">
    <inertial><origin xyz="0.01 0.0 0.04" rpy="0 0 0.3"/><mass value="1.2"/><inertia ixx="0.002" ixy="0.0001" ixz="0" iyy="0.0025" iyz="0.00005" izz="0.003"/></inertial>
  </link>
  <joint name="turn" type="revolute">
    <parent link="base_link"/><child link="turntable"/>
    <origin xyz="0 0 0.05"/><axis xyz="0 0 1"/>
    <limit lower="-2.9" upper="2.9" effort="40" velocity="2"/>
  </joint>
  <link name="carriage">
    <inertial><origin xyz="0.02 0.01 0.05"/><mass value="0.8"/><inertia ixx="0.0011" ixy="0.00005" ixz="-0.00002" iyy="0.0012" iyz="0.00001" izz="0.0008"/></inertial>
  </link>
  <joint name="lift" type="prismatic">
    <parent link="turntable"/><child link="carriage"/>
    <origin xyz="0.03 0.0 0.08" rpy="0.1 -0.15 0.2"/><axis xyz="0.1 0.05 1"/>
    <limit lower="-0.05" upper="0.25" effort="400" velocity="0.6"/>
  </joint>
  <link name="upper_arm">
    <inertial><origin xyz="0 0 -0.15"/><mass value="1.5"/><inertia ixx="0.012" ixy="0" ixz="0.0001" iyy="0.012" iyz="0" izz="0.0008"/></inertial>
  </link>
  <joint name="shoulder" type="revolute">
    <parent link="carriage"/><child link="upper_arm"/>
    <origin xyz="0.05 0 0.1" rpy="0 1.2 0"/><axis xyz="0 1 0"/>
    <limit lower="-2.5" upper="2.5" effort="60" velocity="3"/>
  </joint>
  <link name="forearm">
    <inertial><origin xyz="0.005 0 -0.12"/><mass value="0.9"/><inertia ixx="0.005" ixy="0" ixz="0" iyy="0.005" iyz="0" izz="0.0004"/></inertial>
  </link>
  <joint name="telescope" type="prismatic">
    <parent link="upper_arm"/><child link="forearm"/>
    <origin xyz="0 0 -0.3"/><axis xyz="0 0 -1"/>
    <limit lower="-0.1" upper="0.15" effort="300" velocity="0.4"/>
  </joint>
  <link name="hand">
    <inertial><origin xyz="0 0.0 -0.03"/><mass value="0.4"/><inertia ixx="0.0003" ixy="0" ixz="0" iyy="0.0003" iyz="0" izz="0.0001"/></inertial>
  </link>
  <joint name="wrist" type="revolute">
    <parent link="forearm"/><child link="hand"/>
    <origin xyz="0 0 -0.25"/><axis xyz="0.2 0.9 0.1"/>
    <limit lower="-2.5" upper="2.5" effort="10" velocity="4"/>
  </joint>
  <link name="flange">
    <inertial><origin xyz="0 0 -0.01"/><mass value="0.1"/><inertia ixx="0.00002" ixy="0" ixz="0" iyy="0.00002" iyz="0" izz="0.00003"/></inertial>
  </link>
  <joint name="flange_mount" type="fixed">
    <parent link="hand"/><child link="flange"/>
    <origin xyz="0 0 -0.08"/>
  </joint>
</robot>
