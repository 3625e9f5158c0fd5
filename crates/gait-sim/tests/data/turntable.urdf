<?xml version="1.0"?>
<!-- A disk on a vertical axis (gravity exerts no torque on it) with 0.5 N m of friction loss. -->
<robot name="turntable">
  <link name="world"/>
  <link name="disk"><inertial><mass value="1"/>
    <inertia ixx="0.01" iyy="0.01" izz="0.02" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <joint name="spin" type="continuous"><parent link="world"/><child link="disk"/><axis xyz="0 0 1"/>
    <limit effort="10" velocity="10"/><dynamics friction="0.5"/></joint>
</robot>
