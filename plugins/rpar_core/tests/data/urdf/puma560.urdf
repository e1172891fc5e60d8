<?xml version="1.0"?>
<!-- The PUMA 560 of the Robotics Toolbox (Puma560.py, standard DH), written as a URDF: joint
     origins from the DH table, centres of mass and inertias in each joint frame through a rotated
     <inertial> origin; rpy to 9 digits, an unused xacro namespace and an undeclared attribute prefix,
     as real URDFs have them. -->
<robot name="puma560_urdf" xmlns:xacro="http://www.ros.org/wiki/xacro">
  <link name="world_base"/>
  <joint name="base_fixed" type="fixed"><parent link="world_base"/><child link="base_link"/><origin xyz="0 0 0" rpy="0 0 0"/><axis xyz="0 0 0"/></joint>
  <link name="base_link"/>
  <joint name="j1" type="revolute"><parent link="base_link"/><child link="link1"/><origin xyz="0.000000000 -0.000000000 0.671830000" rpy="0.000000000 0 0"/><axis xyz="0 0 1"/><limit lower="-2.792526803" upper="2.792526803" effort="100" velocity="1.745329252"/></joint>
  <link name="link1"><inertial><origin xyz="0.000000000 0.000000000 0.000000000" rpy="1.570796327 0 0"/><mass value="0"/><inertia ixx="0" iyy="0.35" izz="0" ixy="0" iyz="0" ixz="0"/></inertial></link>
  <joint name="j2" type="revolute"><parent link="link1"/><child link="link2"/><origin xyz="0.000000000 -0.000000000 0.000000000" rpy="1.570796327 0 0"/><axis xyz="0 0 1"/><limit lower="-1.919862177" upper="1.919862177" effort="100" velocity="1.745329252"/></joint>
  <link name="link2"><inertial><origin xyz="0.068000000 0.006000000 0.227500000" rpy="0.000000000 0 0"/><mass value="17.4"/><inertia ixx="0.13" iyy="0.524" izz="0.539" ixy="0" iyz="0" ixz="0"/></inertial></link>
  <joint name="j3" type="revolute"><parent link="link2"/><child link="link3"/><origin xyz="0.431800000 -0.000000000 0.150050000" rpy="0.000000000 0 0"/><axis xyz="0 0 1"/><limit lower="-2.356194490" upper="2.356194490" effort="100" velocity="1.745329252" rpar:note="undeclared prefix"/></joint>
  <link name="link3"><inertial><origin xyz="0.000000000 0.070000000 0.014100000" rpy="-1.570796327 0 0"/><mass value="4.8"/><inertia ixx="0.066" iyy="0.086" izz="0.0125" ixy="0" iyz="0" ixz="0"/></inertial></link>
  <joint name="j4" type="revolute"><parent link="link3"/><child link="link4"/><origin xyz="0.020300000 0.431800000 0.000000000" rpy="-1.570796327 0 0"/><axis xyz="0 0 1"/><limit lower="-4.642575810" upper="4.642575810" effort="100" velocity="3.490658504"/></joint>
  <link name="link4"><inertial><origin xyz="0.000000000 0.000000000 0.019000000" rpy="1.570796327 0 0"/><mass value="0.82"/><inertia ixx="0.0018" iyy="0.0013" izz="0.0018" ixy="0" iyz="0" ixz="0"/></inertial></link>
  <joint name="j5" type="revolute"><parent link="link4"/><child link="link5"/><origin xyz="0.000000000 -0.000000000 0.000000000" rpy="1.570796327 0 0"/><axis xyz="0 0 1"/><limit lower="-1.745329252" upper="1.745329252" effort="100" velocity="3.490658504"/></joint>
  <link name="link5"><inertial><origin xyz="0.000000000 0.000000000 0.000000000" rpy="-1.570796327 0 0"/><mass value="0.34"/><inertia ixx="0.0003" iyy="0.0004" izz="0.0003" ixy="0" iyz="0" ixz="0"/></inertial></link>
  <joint name="j6" type="revolute"><parent link="link5"/><child link="link6"/><origin xyz="0.000000000 0.000000000 0.000000000" rpy="-1.570796327 0 0"/><axis xyz="0 0 1"/><limit lower="-4.642575810" upper="4.642575810" effort="100" velocity="3.490658504"/></joint>
  <link name="link6"><inertial><origin xyz="0.000000000 0.000000000 0.032000000" rpy="0.000000000 0 0"/><mass value="0.09"/><inertia ixx="0.00015" iyy="0.00015" izz="4e-05" ixy="0" iyz="0" ixz="0"/></inertial></link>
  <joint name="flange_fixed" type="fixed"><parent link="link6"/><child link="flange"/><origin xyz="0.000000000 0 0" rpy="0.000000000 0 0"/><axis xyz="0 0 0"/></joint>
  <link name="flange"/>
</robot>
