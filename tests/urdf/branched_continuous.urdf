<?xml version="1.0"?>
<robot name="branched_continuous">
<link name="base"/><link name="l1"/><link name="l2"/><link name="tool"/><link name="camera"/><link name="gripper_finger"/>
  <joint name="j1" type="continuous"><parent link="base"/><child link="l1"/><origin xyz="0 0 0.1" rpy="0 0 0.5"/><axis xyz="0 0 1"/><limit velocity="2" effort="1"/></joint>
  <joint name="j2" type="revolute"><parent link="l1"/><child link="l2"/><origin xyz="0.05 0 0.3" rpy="0.3 -0.2 0.1"/><axis xyz="1 1 0"/><limit lower="-2" upper="2" velocity="1" effort="1"/></joint>
  <joint name="tool_joint" type="fixed"><parent link="l2"/><child link="tool"/><origin xyz="0 0 0.2" rpy="0 1.5707963267948966 0"/></joint>
  <joint name="camera_mount" type="fixed"><parent link="l1"/><child link="camera"/><origin xyz="0.1 0 0"/></joint>
  <joint name="finger" type="prismatic"><parent link="tool"/><child link="gripper_finger"/><axis xyz="1 0 0"/><limit lower="0" upper="0.04" velocity="0.1" effort="10"/></joint>
</robot>
