<?xml version="1.0"?>
<!-- A 1 kg bar, 0.6 x 0.06 x 0.04 m: a box whose corners all miss a narrow ridge it lies across. -->
<robot name="bar">
  <link name="bar">
    <inertial><mass value="1.0"/>
      <inertia ixx="0.00043333333333333337" ixy="0" ixz="0" iyy="0.030133333333333335" iyz="0" izz="0.0303"/></inertial>
    <collision><geometry><box size="0.6 0.06 0.04"/></geometry></collision>
  </link>
</robot>
