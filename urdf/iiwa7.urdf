<?xml version="1.0"?>
<!-- KUKA LBR iiwa 7 R800 for selfmotion: written from shared/robot/iiwa7.md
     (lbr-stack kinematics and inertials, epfl-lasa effort limits). Zero pose = arm straight up.
     Geometry is primitive: one cylinder per link body plus a sphere at the joint, no meshes.
     Collision cylinders are a little shorter than the visuals so that only adjacent links meet at a joint. -->
<robot name="iiwa7">
  <material name="kuka_orange"><color rgba="1.0 0.42 0.04 1.0"/></material>
  <material name="kuka_grey"><color rgba="0.6 0.6 0.6 1.0"/></material>
  <link name="link_0">
    <inertial>
      <origin xyz="-0.012857 0 0.069964" rpy="0 0 0"/>
      <mass value="4.855658"/>
      <inertia ixx="0.017839" ixy="0" ixz="0.000781" iyy="0.022294" iyz="0" izz="0.021334"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.07375" rpy="0 0 0"/>
      <geometry><cylinder radius="0.075" length="0.1475"/></geometry>
      <material name="kuka_grey"/>
    </visual>
    <collision>
      <origin xyz="0 0 0.06375" rpy="0 0 0"/>
      <geometry><cylinder radius="0.0675" length="0.1275"/></geometry>
    </collision>
  </link>
  <link name="link_1">
    <inertial>
      <origin xyz="0 -0.034819 0.123299" rpy="0 0 0"/>
      <mass value="3.394011"/>
      <inertia ixx="0.021383" ixy="0" ixz="0" iyy="0.020403" iyz="0.003797" izz="0.007563"/>
    </inertial>
    <visual>
      <origin xyz="0 -0.00525 0.09625" rpy="0 0 0"/>
      <geometry><cylinder radius="0.065" length="0.1925"/></geometry>
      <material name="kuka_orange"/>
    </visual>
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.065"/></geometry>
      <material name="kuka_orange"/>
    </visual>
    <collision>
      <origin xyz="0 -0.00525 0.09625" rpy="0 0 0"/>
      <geometry><cylinder radius="0.0585" length="0.1525"/></geometry>
    </collision>
  </link>
  <link name="link_2">
    <inertial>
      <origin xyz="0 0.039793 0.086944" rpy="0 0 0"/>
      <mass value="4.031991"/>
      <inertia ixx="0.031697" ixy="0" ixz="0" iyy="0.03008" iyz="0.005889" izz="0.009666"/>
    </inertial>
    <visual>
      <origin xyz="0 0.00525 0.10375" rpy="0 0 0"/>
      <geometry><cylinder radius="0.065" length="0.2075"/></geometry>
      <material name="kuka_orange"/>
    </visual>
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.065"/></geometry>
      <material name="kuka_orange"/>
    </visual>
    <collision>
      <origin xyz="0 0.00525 0.10375" rpy="0 0 0"/>
      <geometry><cylinder radius="0.0585" length="0.1675"/></geometry>
    </collision>
  </link>
  <link name="link_3">
    <inertial>
      <origin xyz="0 0.034819 0.123299" rpy="0 0 0"/>
      <mass value="3.394011"/>
      <inertia ixx="0.021383" ixy="0" ixz="0" iyy="0.020403" iyz="-0.003797" izz="0.007563"/>
    </inertial>
    <visual>
      <origin xyz="0 0.00525 0.09625" rpy="0 0 0"/>
      <geometry><cylinder radius="0.065" length="0.1925"/></geometry>
      <material name="kuka_orange"/>
    </visual>
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.065"/></geometry>
      <material name="kuka_orange"/>
    </visual>
    <collision>
      <origin xyz="0 0.00525 0.09625" rpy="0 0 0"/>
      <geometry><cylinder radius="0.0585" length="0.1525"/></geometry>
    </collision>
  </link>
  <link name="link_4">
    <inertial>
      <origin xyz="0 -0.039793 0.086944" rpy="0 0 0"/>
      <mass value="4.031989"/>
      <inertia ixx="0.031695" ixy="0" ixz="0" iyy="0.030079" iyz="-0.005889" izz="0.009665"/>
    </inertial>
    <visual>
      <origin xyz="0 -0.00525 0.10375" rpy="0 0 0"/>
      <geometry><cylinder radius="0.065" length="0.2075"/></geometry>
      <material name="kuka_orange"/>
    </visual>
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.065"/></geometry>
      <material name="kuka_orange"/>
    </visual>
    <collision>
      <origin xyz="0 -0.00525 0.10375" rpy="0 0 0"/>
      <geometry><cylinder radius="0.0585" length="0.1675"/></geometry>
    </collision>
  </link>
  <link name="link_5">
    <inertial>
      <origin xyz="0 -0.029824 0.076267" rpy="0 0 0"/>
      <mass value="1.529239"/>
      <inertia ixx="0.008485" ixy="0" ixz="0" iyy="0.007136" iyz="0.002806" izz="0.003848"/>
    </inertial>
    <visual>
      <origin xyz="0 -0.03535 0.09625" rpy="0 0 0"/>
      <geometry><cylinder radius="0.06" length="0.1925"/></geometry>
      <material name="kuka_orange"/>
    </visual>
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.06"/></geometry>
      <material name="kuka_orange"/>
    </visual>
    <collision>
      <!-- Shorter than the body: the real forearm narrows below the wrist, so that the flange
           clears it with A6 at ±120°. -->
      <origin xyz="0 -0.03535 0.055" rpy="0 0 0"/>
      <geometry><cylinder radius="0.054" length="0.07"/></geometry>
    </collision>
  </link>
  <link name="link_6">
    <inertial>
      <origin xyz="0 0.07102 0.00495" rpy="0 0 0"/>
      <mass value="2.403626"/>
      <inertia ixx="0.007067" ixy="0" ixz="0" iyy="0.006804" iyz="0.000311" izz="0.004629"/>
    </inertial>
    <visual>
      <origin xyz="0 0.03535 0.0455" rpy="0 0 0"/>
      <geometry><cylinder radius="0.055" length="0.091"/></geometry>
      <material name="kuka_orange"/>
    </visual>
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.055"/></geometry>
      <material name="kuka_orange"/>
    </visual>
    <collision>
      <origin xyz="0 0.03535 0.0455" rpy="0 0 0"/>
      <geometry><cylinder radius="0.0495" length="0.051"/></geometry>
    </collision>
  </link>
  <link name="link_7">
    <inertial>
      <origin xyz="3e-06 -2e-06 0.013782" rpy="0 0 0"/>
      <mass value="0.259474"/>
      <inertia ixx="0.000171" ixy="0" ixz="0" iyy="0.000171" iyz="0" izz="0.000299"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.0175" rpy="0 0 0"/>
      <geometry><cylinder radius="0.04" length="0.035"/></geometry>
      <material name="kuka_grey"/>
    </visual>
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.04"/></geometry>
      <material name="kuka_grey"/>
    </visual>
    <collision>
      <origin xyz="0 0 0.0175" rpy="0 0 0"/>
      <geometry><cylinder radius="0.036" length="0.035"/></geometry>
    </collision>
  </link>
  <link name="link_ee"/>
  <joint name="A1" type="revolute">
    <parent link="link_0"/>
    <child link="link_1"/>
    <origin xyz="0 0 0.1475" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.9670597284" upper="2.9670597284" velocity="1.7104226670" effort="176"/>
  </joint>
  <joint name="A2" type="revolute">
    <parent link="link_1"/>
    <child link="link_2"/>
    <origin xyz="0 -0.0105 0.1925" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.0943951024" upper="2.0943951024" velocity="1.7104226670" effort="176"/>
  </joint>
  <joint name="A3" type="revolute">
    <parent link="link_2"/>
    <child link="link_3"/>
    <origin xyz="0 0.0105 0.2075" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.9670597284" upper="2.9670597284" velocity="1.7453292520" effort="110"/>
  </joint>
  <joint name="A4" type="revolute">
    <parent link="link_3"/>
    <child link="link_4"/>
    <origin xyz="0 0.0105 0.1925" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-2.0943951024" upper="2.0943951024" velocity="2.2689280276" effort="110"/>
  </joint>
  <joint name="A5" type="revolute">
    <parent link="link_4"/>
    <child link="link_5"/>
    <origin xyz="0 -0.0105 0.2075" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.9670597284" upper="2.9670597284" velocity="2.4434609528" effort="110"/>
  </joint>
  <joint name="A6" type="revolute">
    <parent link="link_5"/>
    <child link="link_6"/>
    <origin xyz="0 -0.0707 0.1925" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.0943951024" upper="2.0943951024" velocity="3.1415926536" effort="40"/>
  </joint>
  <joint name="A7" type="revolute">
    <parent link="link_6"/>
    <child link="link_7"/>
    <origin xyz="0 0.0707 0.091" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.0543261910" upper="3.0543261910" velocity="3.1415926536" effort="40"/>
  </joint>
  <joint name="flange" type="fixed">
    <parent link="link_7"/>
    <child link="link_ee"/>
    <origin xyz="0 0 0.035" rpy="0 0 0"/>
  </joint>
</robot>
