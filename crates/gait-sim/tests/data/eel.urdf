<?xml version="1.0"?>
<!-- A floating-base eel: a chain of ten joints of every kind (revolute about general axes,
     continuous, prismatic), rotated joint and inertial frames, and a fin on a fixed bracket. -->
<robot name="eel">
  <link name="head"><inertial><origin xyz="0.05 0 0.01" rpy="0 0 0"/><mass value="2.0"/><inertia ixx="0.004" ixy="0.0002" ixz="0" iyy="0.01" iyz="0" izz="0.011"/></inertial></link>
  <link name="seg0"><inertial><origin xyz="0.06 0.0 -0.002" rpy="0.0 0 -0.0"/><mass value="1.0"/><inertia ixx="0.002" ixy="0.0001" ixz="5e-05" iyy="0.005" iyz="0.0" izz="0.0055"/></inertial></link>
  <link name="seg1"><inertial><origin xyz="0.06 0.003 -0.002" rpy="0.1 0 -0.05"/><mass value="0.93"/><inertia ixx="0.002" ixy="0.0001" ixz="5e-05" iyy="0.005" iyz="0.0" izz="0.0055"/></inertial></link>
  <link name="seg2"><inertial><origin xyz="0.06 0.006 -0.002" rpy="0.2 0 -0.1"/><mass value="0.86"/><inertia ixx="0.002" ixy="0.0001" ixz="5e-05" iyy="0.005" iyz="0.0" izz="0.0055"/></inertial></link>
  <link name="seg3"><inertial><origin xyz="0.06 0.009000000000000001 -0.002" rpy="0.30000000000000004 0 -0.15000000000000002"/><mass value="0.79"/><inertia ixx="0.002" ixy="0.0001" ixz="5e-05" iyy="0.005" iyz="0.0" izz="0.0055"/></inertial></link>
  <link name="seg4"><inertial><origin xyz="0.06 0.012 -0.002" rpy="0.4 0 -0.2"/><mass value="0.72"/><inertia ixx="0.002" ixy="0.0001" ixz="5e-05" iyy="0.005" iyz="0.0" izz="0.0055"/></inertial></link>
  <link name="seg5"><inertial><origin xyz="0.06 0.015 -0.002" rpy="0.5 0 -0.25"/><mass value="0.65"/><inertia ixx="0.002" ixy="0.0001" ixz="5e-05" iyy="0.005" iyz="0.0" izz="0.0055"/></inertial></link>
  <link name="seg6"><inertial><origin xyz="0.06 0.018000000000000002 -0.002" rpy="0.6000000000000001 0 -0.30000000000000004"/><mass value="0.58"/><inertia ixx="0.002" ixy="0.0001" ixz="5e-05" iyy="0.005" iyz="0.0" izz="0.0055"/></inertial></link>
  <link name="seg7"><inertial><origin xyz="0.06 0.021 -0.002" rpy="0.7000000000000001 0 -0.35000000000000003"/><mass value="0.51"/><inertia ixx="0.002" ixy="0.0001" ixz="5e-05" iyy="0.005" iyz="0.0" izz="0.0055"/></inertial></link>
  <link name="seg8"><inertial><origin xyz="0.06 0.024 -0.002" rpy="0.8 0 -0.4"/><mass value="0.44"/><inertia ixx="0.002" ixy="0.0001" ixz="5e-05" iyy="0.005" iyz="0.0" izz="0.0055"/></inertial></link>
  <link name="seg9"><inertial><origin xyz="0.06 0.027 -0.002" rpy="0.9 0 -0.45"/><mass value="0.37"/><inertia ixx="0.002" ixy="0.0001" ixz="5e-05" iyy="0.005" iyz="0.0" izz="0.0055"/></inertial></link>
  <link name="bracket"><inertial><origin xyz="0 0.02 0" rpy="0 0 0"/><mass value="0.1"/><inertia ixx="0.0001" ixy="0" ixz="0" iyy="0.0001" iyz="0" izz="0.0001"/></inertial></link>
  <link name="fin"><inertial><origin xyz="0 0.08 0" rpy="0 0 0"/><mass value="0.3"/><inertia ixx="0.0008" ixy="0" ixz="0" iyy="0.0002" iyz="0" izz="0.0009"/></inertial></link>
  <joint name="j00_revolute" type="revolute"><parent link="head"/><child link="seg0"/><origin xyz="0.12 0 0" rpy="0 0.0 0.0"/><axis xyz="0 0 1"/><limit lower="-2" upper="2" effort="30" velocity="8"/></joint>
  <joint name="j01_revolute" type="revolute"><parent link="seg0"/><child link="seg1"/><origin xyz="0.12 0 0" rpy="0 0.05 0.1"/><axis xyz="0 1 0"/><limit lower="-2" upper="2" effort="30" velocity="8"/></joint>
  <joint name="j02_continuous" type="continuous"><parent link="seg1"/><child link="seg2"/><origin xyz="0.12 0 0" rpy="0 0.1 0.0"/><axis xyz="0.3 0.4 0.866"/><limit effort="30" velocity="8"/></joint>
  <joint name="j03_prismatic" type="prismatic"><parent link="seg2"/><child link="seg3"/><origin xyz="0.12 0 0" rpy="0 0.0 0.1"/><axis xyz="1 0 0"/><limit lower="-0.2" upper="0.2" effort="50" velocity="2"/></joint>
  <joint name="j04_revolute" type="revolute"><parent link="seg3"/><child link="seg4"/><origin xyz="0.12 0 0" rpy="0 0.05 0.0"/><axis xyz="1 1 0"/><limit lower="-2" upper="2" effort="30" velocity="8"/></joint>
  <joint name="j05_continuous" type="continuous"><parent link="seg4"/><child link="seg5"/><origin xyz="0.12 0 0" rpy="0 0.1 0.1"/><axis xyz="0 0 1"/><limit effort="30" velocity="8"/></joint>
  <joint name="j06_revolute" type="revolute"><parent link="seg5"/><child link="seg6"/><origin xyz="0.12 0 0" rpy="0 0.0 0.0"/><axis xyz="0 1 0"/><limit lower="-2" upper="2" effort="30" velocity="8"/></joint>
  <joint name="j07_prismatic" type="prismatic"><parent link="seg6"/><child link="seg7"/><origin xyz="0.12 0 0" rpy="0 0.05 0.1"/><axis xyz="0 0.6 0.8"/><limit lower="-0.2" upper="0.2" effort="50" velocity="2"/></joint>
  <joint name="j08_revolute" type="revolute"><parent link="seg7"/><child link="seg8"/><origin xyz="0.12 0 0" rpy="0 0.1 0.0"/><axis xyz="0 0 1"/><limit lower="-2" upper="2" effort="30" velocity="8"/></joint>
  <joint name="j09_revolute" type="revolute"><parent link="seg8"/><child link="seg9"/><origin xyz="0.12 0 0" rpy="0 0.0 0.1"/><axis xyz="1 0 0"/><limit lower="-2" upper="2" effort="30" velocity="8"/></joint>
  <joint name="fin_mount" type="fixed"><parent link="seg3"/><child link="bracket"/><origin xyz="0.03 0.05 0" rpy="0.3 0 0.2"/></joint>
  <joint name="a_fin" type="revolute"><parent link="bracket"/><child link="fin"/><origin xyz="0 0.04 0"/><axis xyz="0 1 0"/><limit lower="-1" upper="1" effort="5" velocity="5"/></joint>
</robot>
