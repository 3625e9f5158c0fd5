<?xml version="1.0"?>
<!-- A 1 kg solid ball of radius 0.05 m: the height-field tests of the simulator. -->
<robot name="ball">
  <link name="ball">
    <inertial><mass value="1.0"/>
      <inertia ixx="0.001" ixy="0" ixz="0" iyy="0.001" iyz="0" izz="0.001"/></inertial>
    <collision><geometry><sphere radius="0.05"/></geometry></collision>
  </link>
</robot>
