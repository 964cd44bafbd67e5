<?xml version="1.0"?>
<!--
  Truck-mounted knuckle-boom loader crane of seed 000, as fixed by /work/shared/design/MODELS.md
  ("Truck-mounted loader crane (seed 000)"). The numbers are crane-pin's (MODELS.md), not published ones.
  Frames: x forward, y left, z up; zero configuration = booms along +x; psi2, psi3 and the cylinder pivots turn about
  -y so that a positive angle raises. Units: SI ([m], [kg], [kg m^2], [rad], [N/m], [N s/m]).
  Inertias about the CoG: solid box lx x ly x lz: Ixx = m(ly^2+lz^2)/12, Iyy = m(lx^2+lz^2)/12, Izz = m(lx^2+ly^2)/12;
  cylinders (radius r, length L) lie along their frame's x axis: Ixx = m r^2/2, Iyy = Izz = m(3r^2+L^2)/12.

  Hydraulic cylinders (PHYSICS.md section 6): a barrel on a revolute pivot, a rod on a prismatic stroke joint along the
  barrel's x axis, the rod eye at the rod's tip as a planar cut joint (<crane:loop>) to the boom it drives.
  - Barrel frame = pivot frame (origin rpy 0): at pivot angle beta the barrel x axis is (cos beta, 0, sin beta) in the
    parent frame. The cylinder axis runs from the pivot P to the eye E: beta = atan2(E_z - P_z, E_x - P_x).
  - Rod frame origin = piston, 0.1 m (end cap) + stroke s from the pivot along the barrel; the rod eye is at the rod
    frame's x = rod length. Pin-to-pin length = 0.1 + s + rod length, so s = 0 is the fully retracted cylinder:
      lift: |PE| = 1.6 + s (rod 1.5 m),  fold: |PE| = 1.4 + s (rod 1.3 m).
  - Closure at the start angles psi2 = 0.5, psi3 = -0.6 rad (with R(t) the rotation by t about -y):
      lift: P = (0.4, 0, 0.5) in column, E = (0, 0, 2.4) + R(psi2) (1.3, 0, -0.3) = (1.28468, 0, 2.75998)
            lift_pivot0  = 1.19767599386753 rad,  lift_stroke0 = 0.826967252873170 m   (|PE| = 2.42696725287317 m)
      fold: P = (2.8, 0, 0.35) in inner_boom, E = (4.5, 0, 0) + R(psi3) (-0.4, 0, 0.4) = (4.39572, 0, 0.55599)
            fold_pivot0  = 0.128379645345517 rad, fold_stroke0 = 0.208963474667702 m   (|PE| = 1.60896347466770 m)
    Stroke limits 0..1.4 m (lift) and 0..1.2 m (fold) keep the piston inside the barrel; the lift drive's +0.15 m
    ends at 0.977 m, 0.42 m from the limit; the fold stroke starts 0.21 m above full retraction.
-->
<robot name="mobile_crane" xmlns:crane="https://crane-pin.org/urdf">

  <material name="truck_blue"><color rgba="0.15 0.30 0.60 1"/></material>
  <material name="crane_red"><color rgba="0.80 0.15 0.10 1"/></material>
  <material name="steel"><color rgba="0.60 0.62 0.65 1"/></material>
  <material name="chrome"><color rgba="0.85 0.85 0.88 1"/></material>

  <!-- truck chassis, box 7.0 x 2.5 x 1.0 m, 12000 kg -->
  <link name="chassis">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="12000"/>
      <inertia ixx="7250" iyy="50000" izz="55250" ixy="0" ixz="0" iyz="0"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><box size="7.0 2.5 1.0"/></geometry>
      <material name="truck_blue"/>
    </visual>
  </link>

  <!-- column, box 0.6 x 0.6 x 2.4 m, 900 kg -->
  <link name="column">
    <inertial>
      <origin xyz="0 0 1.2" rpy="0 0 0"/>
      <mass value="900"/>
      <inertia ixx="459" iyy="459" izz="54" ixy="0" ixz="0" iyz="0"/>
    </inertial>
    <visual>
      <origin xyz="0 0 1.2" rpy="0 0 0"/>
      <geometry><box size="0.6 0.6 2.4"/></geometry>
      <material name="crane_red"/>
    </visual>
  </link>

  <!-- inner boom, box 4.5 x 0.30 x 0.40 m, 600 kg -->
  <link name="inner_boom">
    <inertial>
      <origin xyz="2.25 0 0" rpy="0 0 0"/>
      <mass value="600"/>
      <inertia ixx="12.5" iyy="1020.5" izz="1017" ixy="0" ixz="0" iyz="0"/>
    </inertial>
    <visual>
      <origin xyz="2.25 0 0" rpy="0 0 0"/>
      <geometry><box size="4.5 0.30 0.40"/></geometry>
      <material name="crane_red"/>
    </visual>
  </link>

  <!-- outer boom, box 3.8 x 0.25 x 0.35 m, 400 kg; the frame extends 0.4 m behind the knuckle as the fold lever
       (the lever is drawn, its mass is in the box) -->
  <link name="outer_boom">
    <inertial>
      <origin xyz="1.9 0 0" rpy="0 0 0"/>
      <mass value="400"/>
      <inertia ixx="6.16666666666667" iyy="485.416666666667" izz="483.416666666667" ixy="0" ixz="0" iyz="0"/>
    </inertial>
    <visual>
      <origin xyz="1.9 0 0" rpy="0 0 0"/>
      <geometry><box size="3.8 0.25 0.35"/></geometry>
      <material name="crane_red"/>
    </visual>
    <visual>
      <origin xyz="-0.2 0 0.2" rpy="0 0 0"/>
      <geometry><box size="0.4 0.25 0.4"/></geometry>
      <material name="crane_red"/>
    </visual>
  </link>

  <!-- telescope, box 3.0 x 0.20 x 0.25 m, 250 kg; tip (rope point) at 3.0 0 0 -->
  <link name="telescope">
    <inertial>
      <origin xyz="1.5 0 0" rpy="0 0 0"/>
      <mass value="250"/>
      <inertia ixx="2.13541666666667" iyy="188.802083333333" izz="188.333333333333" ixy="0" ixz="0" iyz="0"/>
    </inertial>
    <visual>
      <origin xyz="1.5 0 0" rpy="0 0 0"/>
      <geometry><box size="3.0 0.20 0.25"/></geometry>
      <material name="steel"/>
    </visual>
  </link>

  <!-- lift cylinder barrel, cylinder r 0.08 m, length 1.6 m along x, 90 kg -->
  <link name="lift_barrel">
    <inertial>
      <origin xyz="0.8 0 0" rpy="0 0 0"/>
      <mass value="90"/>
      <inertia ixx="0.288" iyy="19.344" izz="19.344" ixy="0" ixz="0" iyz="0"/>
    </inertial>
    <visual>
      <origin xyz="0.8 0 0" rpy="0 1.5708 0"/>
      <geometry><cylinder radius="0.08" length="1.6"/></geometry>
      <material name="steel"/>
    </visual>
  </link>

  <!-- lift cylinder rod, cylinder r 0.05 m, length 1.5 m along x (frame at the piston, eye at 1.5 0 0), 50 kg -->
  <link name="lift_rod">
    <inertial>
      <origin xyz="0.75 0 0" rpy="0 0 0"/>
      <mass value="50"/>
      <inertia ixx="0.0625" iyy="9.40625" izz="9.40625" ixy="0" ixz="0" iyz="0"/>
    </inertial>
    <visual>
      <origin xyz="0.75 0 0" rpy="0 1.5708 0"/>
      <geometry><cylinder radius="0.05" length="1.5"/></geometry>
      <material name="chrome"/>
    </visual>
  </link>

  <!-- fold cylinder barrel, cylinder r 0.07 m, length 1.4 m along x, 70 kg -->
  <link name="fold_barrel">
    <inertial>
      <origin xyz="0.7 0 0" rpy="0 0 0"/>
      <mass value="70"/>
      <inertia ixx="0.1715" iyy="11.5190833333333" izz="11.5190833333333" ixy="0" ixz="0" iyz="0"/>
    </inertial>
    <visual>
      <origin xyz="0.7 0 0" rpy="0 1.5708 0"/>
      <geometry><cylinder radius="0.07" length="1.4"/></geometry>
      <material name="steel"/>
    </visual>
  </link>

  <!-- fold cylinder rod, cylinder r 0.045 m, length 1.3 m along x (frame at the piston, eye at 1.3 0 0), 40 kg -->
  <link name="fold_rod">
    <inertial>
      <origin xyz="0.65 0 0" rpy="0 0 0"/>
      <mass value="40"/>
      <inertia ixx="0.0405" iyy="5.65358333333333" izz="5.65358333333333" ixy="0" ixz="0" iyz="0"/>
    </inertial>
    <visual>
      <origin xyz="0.65 0 0" rpy="0 1.5708 0"/>
      <geometry><cylinder radius="0.045" length="1.3"/></geometry>
      <material name="chrome"/>
    </visual>
  </link>

  <!-- revolute, not continuous (nq = 2 in pinocchio). effort [N or N m] and velocity [rad/s or m/s] are required by
       URDF and unused by crane-pin (drives live in the scenario). -->
  <joint name="psi1" type="revolute">  <!-- slewing; start 0 -->
    <parent link="chassis"/>
    <child link="column"/>
    <origin xyz="-2.0 0 0.5" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.14159" upper="3.14159" effort="1e6" velocity="10"/>
  </joint>

  <joint name="psi2" type="revolute">  <!-- inner boom; start 0.5 rad; follows from the lift loop -->
    <parent link="column"/>
    <child link="inner_boom"/>
    <origin xyz="0 0 2.4" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-0.5" upper="1.5" effort="1e6" velocity="10"/>
  </joint>

  <joint name="psi3" type="revolute">  <!-- knuckle; start -0.6 rad; follows from the fold loop -->
    <parent link="inner_boom"/>
    <child link="outer_boom"/>
    <origin xyz="4.5 0 0" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-2.8" upper="0.5" effort="1e6" velocity="10"/>
  </joint>

  <joint name="z4" type="prismatic">  <!-- telescope extension [m]; start 1.0 m -->
    <parent link="outer_boom"/>
    <child link="telescope"/>
    <origin xyz="0.6 0 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="0" upper="2.5" effort="1e6" velocity="10"/>
  </joint>

  <joint name="lift_pivot" type="revolute">  <!-- passive; start 1.19767599386753 rad (closure, see top) -->
    <parent link="column"/>
    <child link="lift_barrel"/>
    <origin xyz="0.4 0 0.5" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-0.5" upper="2.0" effort="1e6" velocity="10"/>
  </joint>

  <joint name="lift_stroke" type="prismatic">  <!-- driven; start 0.826967252873170 m (closure, see top) -->
    <parent link="lift_barrel"/>
    <child link="lift_rod"/>
    <origin xyz="0.1 0 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="0" upper="1.4" effort="1e6" velocity="10"/>
  </joint>

  <joint name="fold_pivot" type="revolute">  <!-- passive; start 0.128379645345517 rad (closure, see top) -->
    <parent link="inner_boom"/>
    <child link="fold_barrel"/>
    <origin xyz="2.8 0 0.35" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-1.0" upper="1.0" effort="1e6" velocity="10"/>
  </joint>

  <joint name="fold_stroke" type="prismatic">  <!-- driven (hold); start 0.208963474667702 m (closure, see top) -->
    <parent link="fold_barrel"/>
    <child link="fold_rod"/>
    <origin xyz="0.1 0 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="0" upper="1.2" effort="1e6" velocity="10"/>
  </joint>

  <!-- ===================================== crane-pin extension ===================================== -->
  <crane:base link="chassis" type="floating"/>

  <!-- drive capacities for the load charts (crane-pin chart): cylinders push max_load and pull -min_load [N]
       (piston and annulus side), slewing [N m], telescope [N] -->
  <crane:drive joint="lift_stroke" max_load="2.6e5" min_load="-1.5e5"/>
  <crane:drive joint="fold_stroke" max_load="2.5e5" min_load="-2.2e5"/>
  <crane:drive joint="psi1" max_load="3.0e4"/>
  <crane:drive joint="z4" max_load="4.0e4"/>

  <!-- rod eyes: planar cut joints about -y (axis in the rod frame); xyz [m] -->
  <crane:loop name="lift_cylinder" type="planar" link_a="lift_rod" xyz_a="1.5 0 0"
              link_b="inner_boom" xyz_b="1.3 0 -0.3" axis="0 -1 0"/>
  <crane:loop name="fold_cylinder" type="planar" link_a="fold_rod" xyz_a="1.3 0 0"
              link_b="outer_boom" xyz_b="-0.4 0 0.4" axis="0 -1 0"/>

  <!-- hoist rope from the telescope tip to the load the scenario creates: L0 [m], EA [N], damping [N s/m] -->
  <crane:rope name="hoist" link_a="telescope" xyz_a="3.0 0 0" link_b="load" xyz_b="0 0 0"
              length="3.0" ea="1.2e7" damping="2e3"/>

  <!-- tires: unilateral; stiffness [N/m], damping [N s/m] -->
  <crane:support name="t1" link="chassis" xyz="-2.8 -1.0 -0.9" stiffness="2e5 2e5 8e5" damping="2e3 2e3 4e3" unilateral="true"/>
  <crane:support name="t2" link="chassis" xyz="-2.8 1.0 -0.9" stiffness="2e5 2e5 8e5" damping="2e3 2e3 4e3" unilateral="true"/>
  <crane:support name="t3" link="chassis" xyz="0.8 -1.0 -0.9" stiffness="2e5 2e5 8e5" damping="2e3 2e3 4e3" unilateral="true"/>
  <crane:support name="t4" link="chassis" xyz="0.8 1.0 -0.9" stiffness="2e5 2e5 8e5" damping="2e3 2e3 4e3" unilateral="true"/>
  <crane:support name="t5" link="chassis" xyz="2.2 -1.0 -0.9" stiffness="2e5 2e5 8e5" damping="2e3 2e3 4e3" unilateral="true"/>
  <crane:support name="t6" link="chassis" xyz="2.2 1.0 -0.9" stiffness="2e5 2e5 8e5" damping="2e3 2e3 4e3" unilateral="true"/>
  <!-- outriggers: unilateral pads -->
  <crane:support name="o1" link="chassis" xyz="-1.0 -2.3 -0.9" stiffness="3e5 3e5 3e6" damping="3e3 3e3 3e4" unilateral="true"/>
  <crane:support name="o2" link="chassis" xyz="-1.0 2.3 -0.9" stiffness="3e5 3e5 3e6" damping="3e3 3e3 3e4" unilateral="true"/>
  <crane:support name="o3" link="chassis" xyz="2.5 -2.3 -0.9" stiffness="3e5 3e5 3e6" damping="3e3 3e3 3e4" unilateral="true"/>
  <crane:support name="o4" link="chassis" xyz="2.5 2.3 -0.9" stiffness="3e5 3e5 3e6" damping="3e3 3e3 3e4" unilateral="true"/>

  <!-- Joint friction (MODELS.md), one set "set1". sigma0 [1/m], sigma1 [s/m], sigma2 [N s/m], alpha [-], v_s [m/s];
       journal a, a_A, a_B, d_A, d_B, d_C [m]; guide length [m]; rod seal preload [N]. -->
  <crane:friction joint="psi1" model="lugre" sigma0="1e5" sigma1="5" sigma2="0" alpha="2" v_s="0.005">
    <crane:coefficients set="set1" mu_k="0.10" mu_s="0.15"/>
    <crane:journal a="0.2" a_A="0.04" a_B="0.04" d_A="0.08" d_B="0.08" d_C="0.10"/>
  </crane:friction>
  <crane:friction joint="psi2" model="lugre" sigma0="1e5" sigma1="5" sigma2="0" alpha="2" v_s="0.005">
    <crane:coefficients set="set1" mu_k="0.10" mu_s="0.15"/>
    <crane:journal a="0.2" a_A="0.04" a_B="0.04" d_A="0.08" d_B="0.08" d_C="0.10"/>
  </crane:friction>
  <crane:friction joint="psi3" model="lugre" sigma0="1e5" sigma1="5" sigma2="0" alpha="2" v_s="0.005">
    <crane:coefficients set="set1" mu_k="0.10" mu_s="0.15"/>
    <crane:journal a="0.2" a_A="0.04" a_B="0.04" d_A="0.08" d_B="0.08" d_C="0.10"/>
  </crane:friction>
  <crane:friction joint="lift_pivot" model="lugre" sigma0="1e5" sigma1="5" sigma2="0" alpha="2" v_s="0.005">
    <crane:coefficients set="set1" mu_k="0.10" mu_s="0.15"/>
    <crane:journal a="0.2" a_A="0.04" a_B="0.04" d_A="0.08" d_B="0.08" d_C="0.10"/>
  </crane:friction>
  <crane:friction joint="fold_pivot" model="lugre" sigma0="1e5" sigma1="5" sigma2="0" alpha="2" v_s="0.005">
    <crane:coefficients set="set1" mu_k="0.10" mu_s="0.15"/>
    <crane:journal a="0.2" a_A="0.04" a_B="0.04" d_A="0.08" d_B="0.08" d_C="0.10"/>
  </crane:friction>
  <!-- the rod eyes: the cut joints of the cylinder loops are revolute joints too (their normal force from the
       cut-joint reaction lambda) -->
  <crane:friction joint="lift_cylinder" model="lugre" sigma0="1e5" sigma1="5" sigma2="0" alpha="2" v_s="0.005">
    <crane:coefficients set="set1" mu_k="0.10" mu_s="0.15"/>
    <crane:journal a="0.2" a_A="0.04" a_B="0.04" d_A="0.08" d_B="0.08" d_C="0.10"/>
  </crane:friction>
  <crane:friction joint="fold_cylinder" model="lugre" sigma0="1e5" sigma1="5" sigma2="0" alpha="2" v_s="0.005">
    <crane:coefficients set="set1" mu_k="0.10" mu_s="0.15"/>
    <crane:journal a="0.2" a_A="0.04" a_B="0.04" d_A="0.08" d_B="0.08" d_C="0.10"/>
  </crane:friction>
  <crane:friction joint="z4" model="lugre" sigma0="1e7" sigma1="5" sigma2="0" alpha="2" v_s="0.005">
    <crane:coefficients set="set1" mu_k="0.10" mu_s="0.20"/>
    <crane:guide length="1.0"/>
  </crane:friction>
  <crane:friction joint="lift_stroke" model="lugre" sigma0="1e7" sigma1="5" sigma2="0" alpha="2" v_s="0.005">
    <crane:coefficients set="set1" mu_k="0.10" mu_s="0.20"/>
    <crane:guide length="1.0"/>
    <crane:normal preload="2000"/>
  </crane:friction>
  <crane:friction joint="fold_stroke" model="lugre" sigma0="1e7" sigma1="5" sigma2="0" alpha="2" v_s="0.005">
    <crane:coefficients set="set1" mu_k="0.10" mu_s="0.20"/>
    <crane:guide length="1.0"/>
    <crane:normal preload="2000"/>
  </crane:friction>
</robot>
