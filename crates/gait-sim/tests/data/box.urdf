<?xml version="1.0"?>
<!-- A 1 kg box, 0.2 x 0.2 x 0.1 m, free to slide: the friction test of the simulator. -->
<robot name="box">
  <link name="box">
    <inertial><mass value="1.0"/>
      <inertia ixx="0.004166666666666667" ixy="0" ixz="0" iyy="0.004166666666666667" iyz="0" izz="0.006666666666666667"/></inertial>
    <collision><geometry><box size="0.2 0.2 0.1"/></geometry></collision>
  </link>
</robot>
