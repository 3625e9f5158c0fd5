<?xml version="1.0"?>
<!-- A 1 kg cylinder (radius 0.025 m, 0.5 m long) lying along x. -->
<robot name="can">
  <link name="can">
    <inertial><mass value="1.0"/>
      <inertia ixx="0.0003125" ixy="0" ixz="0" iyy="0.0210" iyz="0" izz="0.0210"/></inertial>
    <collision><origin xyz="0 0 0" rpy="0 1.5707963267948966 0"/><geometry><cylinder radius="0.025" length="0.5"/></geometry></collision>
  </link>
</robot>
