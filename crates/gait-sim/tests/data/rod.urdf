<?xml version="1.0"?>
<!-- A 1 kg capsule (radius 0.02 m, 0.5 m between its end centres) lying along x. -->
<robot name="rod">
  <link name="rod">
    <inertial><mass value="1.0"/>
      <inertia ixx="0.0002" ixy="0" ixz="0" iyy="0.0210" iyz="0" izz="0.0210"/></inertial>
    <collision><origin xyz="0 0 0" rpy="0 1.5707963267948966 0"/><geometry><capsule radius="0.02" length="0.5"/></geometry></collision>
  </link>
</robot>
