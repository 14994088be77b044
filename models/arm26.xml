<!--
  OpenSim's Arm26 in MuJoCo: shoulder elevation and elbow flexion, six Thelen 2003 muscles.

  Source of every number below, unless a comment says otherwise: Models/Arm26/arm26.osim of
  github.com/opensim-org/opensim-models (OpenSim 4.0 format; credits: The OpenSim Development Team
  (Reinbolt, J; Seth, A; Habib, A; Hamner, S), adapted from a model by Kate Holzbaur, licence
  CC BY 3.0; Holzbaur, Murray and Delp 2005, Ann. Biomed. Eng. 33, 829-840). A copy is
  tests/data/arm26.osim; docs/arm26.md describes this translation and its validation.

  Frames: OpenSim's ground has y up; this file keeps every OpenSim frame and number and turns the
  whole arm once, at the body "base" (euler 90 deg about x: OpenSim y -> MuJoCo z, OpenSim z ->
  MuJoCo -y). MuJoCo's world is z up, gravity -z; the arm moves roughly in the x-z plane.

  Joints: OpenSim's CustomJoints r_shoulder and r_elbow are pins about one axis each (their other
  transform axes are constant 0), here hinges named like OpenSim's coordinates, with the same axis,
  zero, sign and range. OpenSim does not clamp these coordinates (the model has no joint-limit
  forces); here the range is enforced by MuJoCo's soft limits (see docs/arm26.md).

  Wrapping: MuJoCo wraps tendons around spheres and infinite cylinders only. OpenSim's two
  (finite) cylinders are cylinders here, one of them out of the path; its two ellipsoids are
  spheres (choices and their cost in length: docs/arm26.md). No wrap has a side site: each tendon
  takes the shorter side, as OpenSim's does wherever it wraps (OpenSim's quadrants as side sites
  cost more length; docs/arm26.md).
  Each wrap geom sits in the path segment where OpenSim wraps it.

  Muscles: one general actuator per tendon, dyntype/biastype "user", actdim 2
  (mjData.act = [activation, fiber length (m)]), driven by ptl_mj.physics.actuation.
    dynprm  = F0 (N), optimal fiber length (m), tendon slack length (m), pennation at optimum (rad),
              max contraction velocity (optimal lengths/s), tau_act (s), tau_deact (s), min activation
    biasprm = tendon strain at F0, passive fiber strain at F0, KshapeActive, KshapePassive,
              Af, Flen, force-velocity extrapolation threshold, max pennation (rad)
  All from the .osim's Thelen2003Muscle elements except three it leaves at OpenSim 4.6's
  Thelen2003Muscle defaults: minimum_activation 0.01, fv_linear_extrap_threshold 0.95,
  maximum_pennation_angle acos(0.1) = 1.4706289056333368.
  userdata is the muscles' scratch: a 4-slot error record, then the tendon forces (one per actuator).
-->
<mujoco model="arm26">
  <!-- inertiafromgeom false: only the two <inertial> elements below give mass (the geoms are for show) -->
  <compiler angle="radian" autolimits="true" inertiafromgeom="false"/>
  <!-- gravity: the .osim's 9.8066 m/s^2, along MuJoCo's -z; timestep and integrator as models/arm.xml -->
  <option timestep="0.001" integrator="Euler" gravity="0 0 -9.8066">
    <flag autoreset="disable" contact="disable" island="disable" spring="disable" damper="disable"
          frictionloss="disable"/>
  </option>
  <size nuserdata="10"/>

  <visual>
    <global offwidth="1280" offheight="960"/>
    <headlight ambient="0.4 0.4 0.4" diffuse="0.6 0.6 0.6"/>
  </visual>

  <asset>
    <texture name="sky" type="skybox" builtin="gradient" rgb1="1 1 1" rgb2="0.82 0.85 0.9" width="64" height="64"/>
  </asset>

  <default>
    <!-- soft joint limits as models/arm.xml (OpenSim applies none) -->
    <joint type="hinge" solreflimit="0.004 1" solimplimit="0.95 0.99 0.001"/>
    <geom contype="0" conaffinity="0" rgba="0.85 0.78 0.68 0.45"/>
    <site size="0.004" rgba="0.2 0.2 0.2 1"/>
    <tendon width="0.003" rgba="0.75 0.15 0.15 1"/>
    <general ctrlrange="0 1" dyntype="user" actdim="2" gaintype="fixed" gainprm="0" biastype="user"/>
    <default class="wrap">
      <geom rgba="0.3 0.5 0.9 0.35"/>
      <site size="0.002" rgba="0.3 0.5 0.9 0.6"/>
    </default>
  </default>

  <worldbody>
    <light pos="0.2 -1 1.6" dir="0 1 -1"/>
    <camera name="side" pos="0.1 -1.75 0.75" xyaxes="1 0 0 0 0 1"/>
    <camera name="wide" pos="0.0 -2.6 0.75" xyaxes="1 0 0 0 0 1"/>

    <!-- base: OpenSim's "base" body, welded to ground 0.8 m above its origin (WeldJoint "offset") -->
    <body name="base" pos="0 0 0.8" euler="1.5707963267948966 0 0">
      <geom name="thorax" type="box" pos="-0.06 -0.1 0.1" size="0.06 0.14 0.08" rgba="0.6 0.6 0.65 0.4"/>
      <site name="TRIlong-P1" pos="-0.05365 -0.01373 0.14723"/>
      <site name="BIClong-P1" pos="-0.039235 0.00347 0.14795"/>
      <site name="BIClong-P2" pos="-0.028945 0.01391 0.15639"/>
      <site name="BICshort-P1" pos="0.004675 -0.01231 0.13475"/>
      <site name="BICshort-P2" pos="-0.007075 -0.04004 0.14507"/>
      <!-- WrapCylinder TRIlongglen (radius 0.003, length 0.03), quadrant x: a cylinder, shown but NOT in
           TRIlong's path: OpenSim wraps it in the same segment (P1-P2) as TRIlonghh, and MuJoCo chains
           geoms without a site between them only for parallel cylinders; the sphere for TRIlonghh
           stands for both (docs/arm26.md) -->
      <frame name="TRIlongglen" pos="-0.043905 -0.0039 0.1478" euler="1.37532 -0.294612 2.43596">
        <geom name="TRIlongglen" class="wrap" type="cylinder" size="0.003 0.015"/>
      </frame>

      <!-- r_humerus; joint r_shoulder at base_offset (-0.017545 -0.007 0.17), rotation1 axis -->
      <body name="r_humerus" pos="-0.017545 -0.007 0.17">
        <joint name="r_shoulder_elev" axis="-0.05889802 0.0023 0.99826136" range="-1.57079633 3.14159265"/>
        <inertial pos="0 -0.180496 0" mass="1.864572" diaginertia="0.01481 0.004551 0.013193"/>
        <geom name="r_humerus" type="capsule" fromto="0 0 0 0.0061 -0.2904 -0.0123" size="0.018"/>
        <site name="TRIlong-P2" pos="-0.02714 -0.11441 -0.00664"/>
        <site name="TRIlong-P3" pos="-0.03184 -0.22637 -0.01217"/>
        <site name="TRIlong-P4" pos="-0.01743 -0.26757 -0.01208"/>
        <site name="TRIlat-P1" pos="-0.00599 -0.12646 0.00428"/>
        <site name="TRIlat-P2" pos="-0.02344 -0.14528 0.00928"/>
        <site name="TRIlat-P3" pos="-0.03184 -0.22637 -0.01217"/>
        <site name="TRIlat-P4" pos="-0.01743 -0.26757 -0.01208"/>
        <site name="TRImed-P1" pos="-0.00838 -0.13695 -0.00906"/>
        <site name="TRImed-P2" pos="-0.02601 -0.15139 -0.0108"/>
        <site name="TRImed-P3" pos="-0.03184 -0.22637 -0.01217"/>
        <site name="TRImed-P4" pos="-0.01743 -0.26757 -0.01208"/>
        <site name="BIClong-P3" pos="0.02131 0.01793 0.01028"/>
        <site name="BIClong-P4" pos="0.02378 -0.00511 0.01201"/>
        <site name="BIClong-P5" pos="0.01345 -0.02827 0.00136"/>
        <site name="BIClong-P6" pos="0.01068 -0.07736 -0.00165"/>
        <site name="BIClong-P7" pos="0.01703 -0.12125 0.00024"/>
        <site name="BIClong-P8" pos="0.0228 -0.1754 -0.0063"/>
        <site name="BICshort-P3" pos="0.01117 -0.07576 -0.01101"/>
        <site name="BICshort-P4" pos="0.01703 -0.12125 -0.01079"/>
        <site name="BICshort-P5" pos="0.0228 -0.1754 -0.0063"/>
        <site name="BRA-P1" pos="0.0068 -0.1739 -0.0036"/>
        <!-- WrapEllipsoid TRIlonghh (semi-axes 0.035 0.02 0.02), quadrant z: a sphere of radius 0.035 (its
             long semi-axis: the sphere around it), no side site (the shorter side), standing for it and
             for TRIlongglen in TRIlong's segment P1-P2 (docs/arm26.md) -->
        <frame name="TRIlonghh" pos="-0.0078 -0.0041 -0.0014" euler="3.00162 -0.853466 2.57419">
          <geom name="TRIlonghh" class="wrap" type="sphere" size="0.035"/>
        </frame>
        <!-- WrapEllipsoid BIClonghh (semi-axes 0.025 0.02 0.02), quadrant -y: a sphere of radius 0.02 (its
             short semi-axes), no side site: the tendon takes the shorter side, as OpenSim's does
             wherever it wraps (a side site on -y costs up to 5.8 mm with the arm far behind; docs/arm26.md) -->
        <frame name="BIClonghh" pos="0.0033 0.0073 0.0003" euler="-2.00434 -1.00164 0.975465">
          <geom name="BIClonghh" class="wrap" type="sphere" size="0.02"/>
        </frame>
        <!-- WrapCylinder TRI (radius 0.016, length 0.05), quadrant all: no side site (shorter side) -->
        <frame name="TRI" pos="0.0028 -0.2919 -0.0069" euler="-0.14015 -0.00628319 0.154985">
          <geom name="TRI" class="wrap" type="cylinder" size="0.016 0.025"/>
        </frame>

        <!-- r_ulna_radius_hand; joint r_elbow at r_humerus_offset (0.0061 -0.2904 -0.0123), rotation1 axis -->
        <body name="r_ulna_radius_hand" pos="0.0061 -0.2904 -0.0123">
          <joint name="r_elbow_flex" axis="0.04940001 0.03660001 0.99810825" range="0 2.26892803"/>
          <inertial pos="0 -0.181479 0" mass="1.534315" diaginertia="0.019281 0.001571 0.020062"/>
          <geom name="r_ulna_radius_hand" type="capsule" fromto="0 0 0 -0.0011 -0.23559 0.0943" size="0.014"/>
          <site name="TRIlong-P5" pos="-0.0219 0.01046 -0.00078"/>
          <site name="TRIlat-P5" pos="-0.0219 0.01046 -0.00078"/>
          <site name="TRImed-P5" pos="-0.0219 0.01046 -0.00078"/>
          <site name="BIClong-P9" pos="0.00751 -0.04839 0.02179"/>
          <site name="BICshort-P6" pos="0.00751 -0.04839 0.02179"/>
          <site name="BRA-P2" pos="-0.0032 -0.0239 0.0009"/>
          <!-- the hand: OpenSim's marker r_radius_styloid -->
          <site name="hand" pos="-0.0011 -0.23559 0.0943" size="0.01" rgba="0.1 0.3 0.8 1"/>
        </body>
      </body>
    </body>
  </worldbody>

  <!-- OpenSim's GeometryPaths: path points in order, each wrap object in the segment where OpenSim wraps it -->
  <tendon>
    <spatial name="TRIlong">
      <site site="TRIlong-P1"/>
      <geom geom="TRIlonghh"/>
      <site site="TRIlong-P2"/>
      <site site="TRIlong-P3"/>
      <site site="TRIlong-P4"/>
      <geom geom="TRI"/>
      <site site="TRIlong-P5"/>
    </spatial>
    <spatial name="TRIlat">
      <site site="TRIlat-P1"/>
      <site site="TRIlat-P2"/>
      <site site="TRIlat-P3"/>
      <site site="TRIlat-P4"/>
      <geom geom="TRI"/>
      <site site="TRIlat-P5"/>
    </spatial>
    <spatial name="TRImed">
      <site site="TRImed-P1"/>
      <site site="TRImed-P2"/>
      <site site="TRImed-P3"/>
      <site site="TRImed-P4"/>
      <geom geom="TRI"/>
      <site site="TRImed-P5"/>
    </spatial>
    <spatial name="BIClong">
      <site site="BIClong-P1"/>
      <site site="BIClong-P2"/>
      <geom geom="BIClonghh"/>
      <site site="BIClong-P3"/>
      <site site="BIClong-P4"/>
      <site site="BIClong-P5"/>
      <site site="BIClong-P6"/>
      <site site="BIClong-P7"/>
      <site site="BIClong-P8"/>
      <site site="BIClong-P9"/>
    </spatial>
    <spatial name="BICshort">
      <site site="BICshort-P1"/>
      <site site="BICshort-P2"/>
      <site site="BICshort-P3"/>
      <site site="BICshort-P4"/>
      <site site="BICshort-P5"/>
      <site site="BICshort-P6"/>
    </spatial>
    <spatial name="BRA">
      <site site="BRA-P1"/>
      <geom geom="TRI"/>
      <site site="BRA-P2"/>
    </spatial>
  </tendon>

  <!-- OpenSim's ForceSet order: TRIlong, TRIlat, TRImed, BIClong, BICshort, BRA -->
  <actuator>
    <general name="TRIlong" tendon="TRIlong"
             dynprm="798.52 0.134 0.143 0.20943951 10 0.01 0.04 0.01"
             biasprm="0.033 0.6 0.5 4 0.3 1.8 0.95 1.4706289056333368"/>
    <general name="TRIlat" tendon="TRIlat"
             dynprm="624.3 0.1138 0.098 0.15707963 10 0.01 0.04 0.01"
             biasprm="0.033 0.6 0.5 4 0.3 1.8 0.95 1.4706289056333368"/>
    <general name="TRImed" tendon="TRImed"
             dynprm="624.3 0.1138 0.0908 0.15707963 10 0.01 0.04 0.01"
             biasprm="0.033 0.6 0.5 4 0.3 1.8 0.95 1.4706289056333368"/>
    <general name="BIClong" tendon="BIClong"
             dynprm="624.3 0.1157 0.2723 0 10 0.01 0.04 0.01"
             biasprm="0.033 0.6 0.5 4 0.3 1.8 0.95 1.4706289056333368"/>
    <general name="BICshort" tendon="BICshort"
             dynprm="435.56 0.1321 0.1923 0 10 0.01 0.04 0.01"
             biasprm="0.033 0.6 0.5 4 0.3 1.8 0.95 1.4706289056333368"/>
    <general name="BRA" tendon="BRA"
             dynprm="987.26 0.0858 0.0535 0 10 0.01 0.04 0.01"
             biasprm="0.033 0.6 0.5 4 0.3 1.8 0.95 1.4706289056333368"/>
  </actuator>
</mujoco>
