<?xml version="1.0" ?>
<robot name="ur5e">
    <!-- links -  main serial chain -->
    <link name="base_link"/>
    <link name="base_link_inertia">
        <visual>
            <origin rpy="0 0 3.141592653589793" xyz="0 0 0"/>
            <geometry>
                <mesh filename="visual/base_cable_labels.obj"/>
            </geometry>
        </visual>
        <!-- Base joint -->
        <collision>
            <origin rpy="0 0 0" xyz="0.0 0.0 0.012"/>
            <geometry>
                <sphere radius="0.07"/>
            </geometry>
        </collision>
        <!-- Cable connector -->
        <collision>
            <origin rpy="0 0 0" xyz="0.0 -0.08 0.02"/>
            <geometry>
                <sphere radius="0.03"/>
            </geometry>
        </collision>
        <inertial>
            <mass value="4.0"/>
            <origin rpy="0 0 0" xyz="0 0 0"/>
            <inertia ixx="0.00443333156" ixy="0.0" ixz="0.0" iyy="0.00443333156" iyz="0.0" izz="0.0072"/>
        </inertial>
    </link>
    <link name="shoulder_link">
        <visual>
            <origin rpy="0 0 3.141592653589793" xyz="0 0 0"/>
            <geometry>
                <mesh filename="visual/shoulder.obj"/>
            </geometry>
        </visual>
        <collision>
            <origin rpy="0 0 3.141592653589793" xyz="0 0 0"/>
            <geometry>
                <mesh filename="collision/shoulder.obj"/>
            </geometry>
        </collision>
        <inertial>
            <mass value="3.7"/>
            <origin rpy="0 0 0" xyz="0 0 0"/>
            <inertia ixx="0.010267495893" ixy="0.0" ixz="0.0" iyy="0.010267495893" iyz="0.0" izz="0.00666"/>
        </inertial>
    </link>
    <link name="upper_arm_link">
        <visual>
            <origin rpy="1.5707963267948966 0 -1.5707963267948966" xyz="0 0 0.138"/>
            <geometry>
                <mesh filename="visual/upperarm.obj"/>
            </geometry>
        </visual>
        <collision>
            <origin rpy="1.5707963267948966 0 -1.5707963267948966" xyz="0 0 0.138"/>
            <geometry>
                <mesh filename="collision/upperarm.obj"/>
            </geometry>
        </collision>
        <inertial>
            <mass value="8.393"/>
            <origin rpy="0 1.5707963267948966 0" xyz="-0.2125 0.0 0.138"/>
            <inertia ixx="0.1338857818623325" ixy="0.0" ixz="0.0" iyy="0.1338857818623325" iyz="0.0" izz="0.0151074"/>
        </inertial>
    </link>
    <link name="forearm_link">
        <visual>
            <origin rpy="1.5707963267948966 0 -1.5707963267948966" xyz="0 0 0.007"/>
            <geometry>
                <mesh filename="visual/forearm.obj"/>
            </geometry>
        </visual>
        <collision>
            <origin rpy="1.5707963267948966 0 -1.5707963267948966" xyz="0 0 0.007"/>
            <geometry>
                <mesh filename="collision/forearm.obj"/>
            </geometry>
        </collision>
        <inertial>
            <mass value="2.275"/>
            <origin rpy="0 1.5707963267948966 0" xyz="-0.1961 0.0 0.007"/>
            <inertia ixx="0.031209355099586295" ixy="0.0" ixz="0.0" iyy="0.031209355099586295" iyz="0.0"
                     izz="0.004095"/>
        </inertial>
    </link>
    <link name="wrist_1_link">
        <visual>
            <origin rpy="1.5707963267948966 0 0" xyz="0 0 -0.127"/>
            <geometry>
                <mesh filename="visual/wrist1.obj"/>
            </geometry>
        </visual>
        <collision>
            <origin rpy="1.5707963267948966 0 0" xyz="0 0 -0.127"/>
            <geometry>
                <mesh filename="collision/wrist1.obj"/>
            </geometry>
        </collision>
        <inertial>
            <mass value="1.219"/>
            <origin rpy="0 0 0" xyz="0 0 0"/>
            <inertia ixx="0.0025598989760400002" ixy="0.0" ixz="0.0" iyy="0.0025598989760400002" iyz="0.0"
                     izz="0.0021942"/>
        </inertial>
    </link>
    <link name="wrist_2_link">
        <visual>
            <origin rpy="0 0 0" xyz="0 0 -0.0997"/>
            <geometry>
                <mesh filename="visual/wrist2.obj"/>
            </geometry>
        </visual>
        <collision>
            <origin rpy="0 0 0" xyz="0 0 -0.0997"/>
            <geometry>
                <mesh filename="collision/wrist2.obj"/>
            </geometry>
        </collision>
        <inertial>
            <mass value="1.219"/>
            <origin rpy="0 0 0" xyz="0 0 0"/>
            <inertia ixx="0.0025598989760400002" ixy="0.0" ixz="0.0" iyy="0.0025598989760400002" iyz="0.0"
                     izz="0.0021942"/>
        </inertial>
    </link>
    <link name="wrist_3_link">
        <visual>
            <origin rpy="1.5707963267948966 0 0" xyz="0 0 -0.0989"/>
            <geometry>
                <mesh filename="visual/wrist3.obj"/>
            </geometry>
        </visual>
        <collision>
            <origin rpy="1.5707963267948966 0 0" xyz="0 0 -0.0989"/>
            <geometry>
                <mesh filename="collision/wrist3.obj"/>
            </geometry>
        </collision>
        <inertial>
            <mass value="0.1879"/>
            <origin rpy="0 0 0" xyz="0.0 0.0 -0.0229"/>
            <inertia ixx="9.890410052167731e-05" ixy="0.0" ixz="0.0" iyy="9.890410052167731e-05" iyz="0.0"
                     izz="0.0001321171875"/>
        </inertial>
    </link>
    <!-- joints - main serial chain -->
    <joint name="base_link-base_link_inertia" type="fixed">
        <parent link="base_link"/>
        <child link="base_link_inertia"/>
        <!-- 'base_link' is REP-103 aligned (so X+ forward), while the internal
               frames of the robot/controller have X+ pointing backwards.
               Use the joint between 'base_link' and 'base_link_inertia' (a dummy
               link/frame) to introduce the necessary rotation over Z (of pi rad).
          -->
        <origin rpy="0 0 3.141592653589793" xyz="0 0 0"/>
    </joint>
    <joint name="shoulder_pan_joint" type="revolute">
        <parent link="base_link_inertia"/>
        <child link="shoulder_link"/>
        <origin rpy="0 0 0" xyz="0 0 0.1625"/>
        <axis xyz="0 0 1"/>
        <limit drake:acceleration="2.5" effort="150.0" lower="-6.283185307179586" upper="6.283185307179586"
               velocity="3.141592653589793"/>
        <dynamics damping="0" friction="0"/>
    </joint>
    <joint name="shoulder_lift_joint" type="revolute">
        <parent link="shoulder_link"/>
        <child link="upper_arm_link"/>
        <origin rpy="1.570796327 0 0" xyz="0 0 0"/>
        <axis xyz="0 0 1"/>
        <limit drake:acceleration="2.5" effort="150.0" lower="-6.283185307179586" upper="6.283185307179586"
               velocity="3.141592653589793"/>
        <dynamics damping="0" friction="0"/>
    </joint>
    <joint name="elbow_joint" type="revolute">
        <parent link="upper_arm_link"/>
        <child link="forearm_link"/>
        <origin rpy="0 0 0" xyz="-0.425 0 0"/>
        <axis xyz="0 0 1"/>
        <limit drake:acceleration="2.5" effort="150.0" lower="-3.141592653589793" upper="3.141592653589793"
               velocity="3.141592653589793"/>
        <dynamics damping="0" friction="0"/>
    </joint>
    <joint name="wrist_1_joint" type="revolute">
        <parent link="forearm_link"/>
        <child link="wrist_1_link"/>
        <origin rpy="0 0 0" xyz="-0.3922 0 0.1333"/>
        <axis xyz="0 0 1"/>
        <limit drake:acceleration="2.5" effort="28.0" lower="-6.283185307179586" upper="6.283185307179586"
               velocity="3.141592653589793"/>
        <dynamics damping="0" friction="0"/>
    </joint>
    <joint name="wrist_2_joint" type="revolute">
        <parent link="wrist_1_link"/>
        <child link="wrist_2_link"/>
        <origin rpy="1.570796327 0 0" xyz="0 -0.0997 -2.044881182297852e-11"/>
        <axis xyz="0 0 1"/>
        <limit drake:acceleration="2.5" effort="28.0" lower="-6.283185307179586" upper="6.283185307179586"
               velocity="3.141592653589793"/>
        <dynamics damping="0" friction="0"/>
    </joint>
    <joint name="wrist_3_joint" type="revolute">
        <parent link="wrist_2_link"/>
        <child link="wrist_3_link"/>
        <origin rpy="1.570796326589793 3.141592653589793 3.141592653589793" xyz="0 0.0996 -2.042830148012698e-11"/>
        <axis xyz="0 0 1"/>
        <limit drake:acceleration="2.5" effort="28.0" lower="-6.283185307179586" upper="6.283185307179586"
               velocity="3.141592653589793"/>
        <dynamics damping="0" friction="0"/>
    </joint>
    <!--  Specify which and how joints are actuated -->
    <transmission name="shoulder_pan_trans">
        <type>transmission_interface/SimpleTransmission</type>
        <joint name="shoulder_pan_joint">
            <hardwareInterface>hardware_interface/PositionJointInterface</hardwareInterface>
        </joint>
        <actuator name="shoulder_pan_motor">
            <mechanicalReduction>1</mechanicalReduction>
        </actuator>
    </transmission>
    <transmission name="shoulder_lift_trans">
        <type>transmission_interface/SimpleTransmission</type>
        <joint name="shoulder_lift_joint">
            <hardwareInterface>hardware_interface/PositionJointInterface</hardwareInterface>
        </joint>
        <actuator name="shoulder_lift_motor">
            <mechanicalReduction>1</mechanicalReduction>
        </actuator>
    </transmission>
    <transmission name="elbow_trans">
        <type>transmission_interface/SimpleTransmission</type>
        <joint name="elbow_joint">
            <hardwareInterface>hardware_interface/PositionJointInterface</hardwareInterface>
        </joint>
        <actuator name="elbow_motor">
            <mechanicalReduction>1</mechanicalReduction>
        </actuator>
    </transmission>
    <transmission name="wrist_1_trans">
        <type>transmission_interface/SimpleTransmission</type>
        <joint name="wrist_1_joint">
            <hardwareInterface>hardware_interface/PositionJointInterface</hardwareInterface>
        </joint>
        <actuator name="wrist_1_motor">
            <mechanicalReduction>1</mechanicalReduction>
        </actuator>
    </transmission>
    <transmission name="wrist_2_trans">
        <type>transmission_interface/SimpleTransmission</type>
        <joint name="wrist_2_joint">
            <hardwareInterface>hardware_interface/PositionJointInterface</hardwareInterface>
        </joint>
        <actuator name="wrist_2_motor">
            <mechanicalReduction>1</mechanicalReduction>
        </actuator>
    </transmission>
    <transmission name="wrist_3_trans">
        <type>transmission_interface/SimpleTransmission</type>
        <joint name="wrist_3_joint">
            <hardwareInterface>hardware_interface/PositionJointInterface</hardwareInterface>
        </joint>
        <actuator name="wrist_3_motor">
            <mechanicalReduction>1</mechanicalReduction>
        </actuator>
    </transmission>
    <!-- ROS-Industrial 'base' frame - base_link to UR 'Base' Coordinates transform -->
    <link name="base"/>
    <joint name="base_link-base_fixed_joint" type="fixed">
        <!-- Note the rotation over Z of pi radians - as base_link is REP-103
               aligned (i.e., has X+ forward, Y+ left and Z+ up), this is needed
               to correctly align 'base' with the 'Base' coordinate system of
               the UR controller.
          -->
        <origin rpy="0 0 3.141592653589793" xyz="0 0 0"/>
        <parent link="base_link"/>
        <child link="base"/>
    </joint>
    <!-- ROS-Industrial 'flange' frame - attachment point for EEF models -->
    <link name="flange"/>
    <joint name="wrist_3-flange" type="fixed">
        <parent link="wrist_3_link"/>
        <child link="flange"/>
        <origin rpy="0 -1.5707963267948966 -1.5707963267948966" xyz="0 0 0"/>
    </joint>
    <!-- ROS-Industrial 'tool0' frame - all-zeros tool frame -->
    <link name="tool0"/>
    <joint name="flange-tool0" type="fixed">
        <!-- default toolframe - X+ left, Y+ up, Z+ front -->
        <origin rpy="1.5707963267948966 0 1.5707963267948966" xyz="0 0 0"/>
        <parent link="flange"/>
        <child link="tool0"/>
    </joint>
</robot>