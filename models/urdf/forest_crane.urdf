<?xml version="1.0"?>
<!--
  Forest crane (timber loader) of seed 001, as fixed by /work/shared/design/MODELS.md ("Forest crane (seed 001)").
  Masses, lengths, supports and the seat point are crane-pin's numbers (MODELS.md); the joint friction and bearing
  geometry are seed 001 Table 1 as published (j5 and j6 share the "5, 6" row).
  Frames: x forward, y left, z up; zero configuration = booms along +x. Luffing joints j2, j3 turn about -y so that a
  positive angle raises the boom. Units: SI ([m], [kg], [kg m^2], [rad], [N/m], [N s/m]).
  Inertias about the CoG: solid box lx x ly x lz: Ixx = m(ly^2+lz^2)/12, Iyy = m(lx^2+lz^2)/12, Izz = m(lx^2+ly^2)/12;
  trunk cylinder radius r, length L along x: Ixx = m r^2/2, Iyy = Izz = m(3r^2+L^2)/12.
  The trunk offset d of seed 001 is 0 here; scenarios set it through [payload] com = [d, 0, -0.35].
  Start (MODELS.md): j1 = 0, j2 = 0.35, j3 = -0.90 rad, j4 = 1.5 m, j7 = 0; all inside the limits below.
-->
<robot name="forest_crane" xmlns:crane="https://crane-pin.org/urdf">

  <material name="frame_grey"><color rgba="0.35 0.35 0.38 1"/></material>
  <material name="crane_yellow"><color rgba="0.95 0.75 0.10 1"/></material>
  <material name="steel"><color rgba="0.60 0.62 0.65 1"/></material>
  <material name="wood"><color rgba="0.55 0.38 0.20 1"/></material>

  <!-- b1: platform, box 5.0 x 2.4 x 0.8 m, 9000 kg, CoG at the frame origin -->
  <link name="platform">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="9000"/>
      <inertia ixx="4800" iyy="19230" izz="23070" ixy="0" ixz="0" iyz="0"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><box size="5.0 2.4 0.8"/></geometry>
      <material name="frame_grey"/>
    </visual>
  </link>

  <!-- c1: column, box 0.5 x 0.5 x 2.2 m, 800 kg, CoG 1.1 m above the slewing bearing -->
  <link name="column">
    <inertial>
      <origin xyz="0 0 1.1" rpy="0 0 0"/>
      <mass value="800"/>
      <inertia ixx="339.333333333333" iyy="339.333333333333" izz="33.3333333333333" ixy="0" ixz="0" iyz="0"/>
    </inertial>
    <visual>
      <origin xyz="0 0 1.1" rpy="0 0 0"/>
      <geometry><box size="0.5 0.5 2.2"/></geometry>
      <material name="crane_yellow"/>
    </visual>
  </link>

  <!-- c2: boom, box 4.2 x 0.30 x 0.35 m, 450 kg -->
  <link name="boom">
    <inertial>
      <origin xyz="2.1 0 0" rpy="0 0 0"/>
      <mass value="450"/>
      <inertia ixx="7.96875" iyy="666.09375" izz="664.875" ixy="0" ixz="0" iyz="0"/>
    </inertial>
    <visual>
      <origin xyz="2.1 0 0" rpy="0 0 0"/>
      <geometry><box size="4.2 0.30 0.35"/></geometry>
      <material name="crane_yellow"/>
    </visual>
  </link>

  <!-- c3: jib, box 3.4 x 0.25 x 0.30 m, 300 kg -->
  <link name="jib">
    <inertial>
      <origin xyz="1.7 0 0" rpy="0 0 0"/>
      <mass value="300"/>
      <inertia ixx="3.8125" iyy="291.25" izz="290.5625" ixy="0" ixz="0" iyz="0"/>
    </inertial>
    <visual>
      <origin xyz="1.7 0 0" rpy="0 0 0"/>
      <geometry><box size="3.4 0.25 0.30"/></geometry>
      <material name="crane_yellow"/>
    </visual>
  </link>

  <!-- c4: telescope (extension), box 3.0 x 0.20 x 0.22 m, 160 kg -->
  <link name="telescope">
    <inertial>
      <origin xyz="1.4 0 0" rpy="0 0 0"/>
      <mass value="160"/>
      <inertia ixx="1.17866666666667" iyy="120.645333333333" izz="120.533333333333" ixy="0" ixz="0" iyz="0"/>
    </inertial>
    <visual>
      <origin xyz="1.4 0 0" rpy="0 0 0"/>
      <geometry><box size="3.0 0.20 0.22"/></geometry>
      <material name="steel"/>
    </visual>
  </link>

  <!-- c5: link (passive pendulum about y), box 0.10 x 0.10 x 0.15 m, 15 kg -->
  <link name="link">
    <inertial>
      <origin xyz="0 0 -0.075" rpy="0 0 0"/>
      <mass value="15"/>
      <inertia ixx="0.040625" iyy="0.040625" izz="0.025" ixy="0" ixz="0" iyz="0"/>
    </inertial>
    <visual>
      <origin xyz="0 0 -0.075" rpy="0 0 0"/>
      <geometry><box size="0.10 0.10 0.15"/></geometry>
      <material name="steel"/>
    </visual>
  </link>

  <!-- c6: rotator + grapple (passive about x), box 0.4 x 0.4 x 0.5 m, 210 kg -->
  <link name="rotator">
    <inertial>
      <origin xyz="0 0 -0.25" rpy="0 0 0"/>
      <mass value="210"/>
      <inertia ixx="7.175" iyy="7.175" izz="5.6" ixy="0" ixz="0" iyz="0"/>
    </inertial>
    <visual>
      <origin xyz="0 0 -0.25" rpy="0 0 0"/>
      <geometry><box size="0.4 0.4 0.5"/></geometry>
      <material name="frame_grey"/>
    </visual>
  </link>

  <!-- c7: gripped trunk, cylinder r 0.25 m, length 5.0 m along x, 970 kg, CoG (d, 0, -0.35) with d = 0 -->
  <link name="trunk">
    <inertial>
      <origin xyz="0 0 -0.35" rpy="0 0 0"/>
      <mass value="970"/>
      <inertia ixx="30.3125" iyy="2035.98958333333" izz="2035.98958333333" ixy="0" ixz="0" iyz="0"/>
    </inertial>
    <visual>
      <!-- a URDF cylinder's axis is z: pitch by pi/2 to lay it along x -->
      <origin xyz="0 0 -0.35" rpy="0 1.5708 0"/>
      <geometry><cylinder radius="0.25" length="5.0"/></geometry>
      <material name="wood"/>
    </visual>
  </link>

  <!-- revolute, not continuous: a continuous joint has nq = 2 in pinocchio. effort [N or N m], velocity [rad/s or m/s]
       are required by URDF and unused by crane-pin (drives live in the scenario). -->
  <joint name="j1" type="revolute">  <!-- slewing -->
    <parent link="platform"/>
    <child link="column"/>
    <origin xyz="2.0 0 0.4" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.14159" upper="3.14159" effort="1e6" velocity="10"/>
  </joint>

  <joint name="j2" type="revolute">  <!-- boom luffing; start 0.35 rad -->
    <parent link="column"/>
    <child link="boom"/>
    <origin xyz="0 0 2.2" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-1.0" upper="1.5" effort="1e6" velocity="10"/>
  </joint>

  <joint name="j3" type="revolute">  <!-- jib luffing; start -0.90 rad, inside [-2.8, 0.5] -->
    <parent link="boom"/>
    <child link="jib"/>
    <origin xyz="4.2 0 0" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-2.8" upper="0.5" effort="1e6" velocity="10"/>
  </joint>

  <joint name="j4" type="prismatic">  <!-- telescope extension [m]; start 1.5 m -->
    <parent link="jib"/>
    <child link="telescope"/>
    <origin xyz="0.8 0 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="0" upper="2.0" effort="1e6" velocity="10"/>
  </joint>

  <joint name="j5" type="revolute">  <!-- passive -->
    <parent link="telescope"/>
    <child link="link"/>
    <origin xyz="2.8 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-1.57" upper="1.57" effort="1e6" velocity="10"/>
  </joint>

  <joint name="j6" type="revolute">  <!-- passive -->
    <parent link="link"/>
    <child link="rotator"/>
    <origin xyz="0 0 -0.15" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-1.57" upper="1.57" effort="1e6" velocity="10"/>
  </joint>

  <joint name="j7" type="revolute">  <!-- rotator -->
    <parent link="rotator"/>
    <child link="trunk"/>
    <origin xyz="0 0 -0.5" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.14159" upper="3.14159" effort="1e6" velocity="10"/>
  </joint>

  <!-- ===================================== crane-pin extension ===================================== -->
  <crane:base link="platform" type="floating"/>

  <!-- platform supports: bilateral linear spring-dampers (seed 001); stiffness [N/m], damping [N s/m] -->
  <crane:support name="s1" link="platform" xyz="-2.2 -1.1 -0.4" stiffness="2e5 2e5 1.5e6" damping="2e3 2e3 1.5e4"/>
  <crane:support name="s2" link="platform" xyz="-2.2 1.1 -0.4" stiffness="2e5 2e5 1.5e6" damping="2e3 2e3 1.5e4"/>
  <crane:support name="s3" link="platform" xyz="-0.75 -1.1 -0.4" stiffness="2e5 2e5 1.5e6" damping="2e3 2e3 1.5e4"/>
  <crane:support name="s4" link="platform" xyz="-0.75 1.1 -0.4" stiffness="2e5 2e5 1.5e6" damping="2e3 2e3 1.5e4"/>
  <crane:support name="s5" link="platform" xyz="0.75 -1.1 -0.4" stiffness="2e5 2e5 1.5e6" damping="2e3 2e3 1.5e4"/>
  <crane:support name="s6" link="platform" xyz="0.75 1.1 -0.4" stiffness="2e5 2e5 1.5e6" damping="2e3 2e3 1.5e4"/>
  <crane:support name="s7" link="platform" xyz="2.2 -1.1 -0.4" stiffness="2e5 2e5 1.5e6" damping="2e3 2e3 1.5e4"/>
  <crane:support name="s8" link="platform" xyz="2.2 1.1 -0.4" stiffness="2e5 2e5 1.5e6" damping="2e3 2e3 1.5e4"/>

  <!-- drive capacities for the load charts (crane-pin chart): max_load / min_load [N m] or [N] (telescope);
       j2 about 10 t m of net lifting moment above the booms' own weight -->
  <crane:drive joint="j1" max_load="2.5e4"/>
  <crane:drive joint="j2" max_load="1.7e5"/>
  <crane:drive joint="j3" max_load="9.0e4"/>
  <crane:drive joint="j4" max_load="2.5e4"/>
  <crane:drive joint="j7" max_load="5.0e3"/>

  <!-- operator seat r_O [m] in the column frame (seed 001 eq. 2.5) -->
  <crane:point name="seat" link="column" xyz="-0.5 -0.5 1.5"/>

  <!-- Joint friction, seed 001 Table 1. sigma0 [1/m], sigma1 [s/m], sigma2 [N s/m], alpha [-], v_s [m/s];
       set1 = normal (greased) joints, set2 = non-greased; journal a, a_A, a_B, d_A, d_B, d_C [m]. -->
  <crane:friction joint="j1" model="lugre" sigma0="1e5" sigma1="5" sigma2="0" alpha="2" v_s="0.005">
    <crane:coefficients set="set1" mu_k="0.15" mu_s="0.20"/>
    <crane:coefficients set="set2" mu_k="0.07" mu_s="0.10"/>
    <crane:journal a="0.2" a_A="0.04" a_B="0.04" d_A="0.085" d_B="0.085" d_C="0.10"/>
  </crane:friction>
  <crane:friction joint="j2" model="lugre" sigma0="1e5" sigma1="5" sigma2="0" alpha="2" v_s="0.005">
    <crane:coefficients set="set1" mu_k="0.10" mu_s="0.15"/>
    <crane:coefficients set="set2" mu_k="0.07" mu_s="0.10"/>
    <crane:journal a="0.15" a_A="0.03" a_B="0.03" d_A="0.055" d_B="0.055" d_C="0.06"/>
  </crane:friction>
  <crane:friction joint="j3" model="lugre" sigma0="1e5" sigma1="5" sigma2="0" alpha="2" v_s="0.005">
    <crane:coefficients set="set1" mu_k="0.10" mu_s="0.20"/>
    <crane:coefficients set="set2" mu_k="0.05" mu_s="0.15"/>
    <crane:journal a="0.15" a_A="0.03" a_B="0.03" d_A="0.055" d_B="0.055" d_C="0.06"/>
  </crane:friction>
  <crane:friction joint="j4" model="lugre" sigma0="1e7" sigma1="5" sigma2="0" alpha="2" v_s="0.005">
    <crane:coefficients set="set1" mu_k="0.10" mu_s="0.20"/>
    <crane:coefficients set="set2" mu_k="0.20" mu_s="0.30"/>
    <!-- overlap of telescope and jib l(z4) = 2.6 - z4 [m]: 2.6 m retracted, 0.6 m at the limit z4 = 2.0 m -->
    <!-- the telescope frame's origin is its rear end: the overlap's centre is l/2 = 1.3 - 0.5 z4 ahead of it -->
    <crane:guide length="2.6" length_rate="-1" width="0.2" offset="1.3" offset_rate="-0.5"/>
    <!-- PHYSICS.md: the torsion about the sliding axis loads the guide when its width is given -->
    <crane:normal torsion="true"/>
  </crane:friction>
  <crane:friction joint="j5" model="lugre" sigma0="1e5" sigma1="5" sigma2="0" alpha="2" v_s="0.005">
    <crane:coefficients set="set1" mu_k="0.15" mu_s="0.20"/>
    <crane:coefficients set="set2" mu_k="0.20" mu_s="0.35"/>
    <crane:journal a="0.10" a_A="0.02" a_B="0.02" d_A="0.040" d_B="0.040" d_C="0.05"/>
  </crane:friction>
  <crane:friction joint="j6" model="lugre" sigma0="1e5" sigma1="5" sigma2="0" alpha="2" v_s="0.005">
    <crane:coefficients set="set1" mu_k="0.15" mu_s="0.20"/>
    <crane:coefficients set="set2" mu_k="0.20" mu_s="0.35"/>
    <crane:journal a="0.10" a_A="0.02" a_B="0.02" d_A="0.040" d_B="0.040" d_C="0.05"/>
  </crane:friction>
  <crane:friction joint="j7" model="lugre" sigma0="1e5" sigma1="5" sigma2="0" alpha="2" v_s="0.005">
    <crane:coefficients set="set1" mu_k="0.15" mu_s="0.20"/>
    <crane:coefficients set="set2" mu_k="0.10" mu_s="0.15"/>
    <crane:journal a="0.25" a_A="0.05" a_B="0.05" d_A="0.065" d_B="0.065" d_C="0.05"/>
  </crane:friction>
</robot>
