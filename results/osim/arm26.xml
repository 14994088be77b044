<!--
  arm26: converted from arm26.osim by python -m ptl_mj.osim convert (docs/osim.md).

  Every number is the .osim's unless its comment says how it was derived. OpenSim's y-up ground is
  turned once (frame "ground", 90 deg about x). Joints are named like OpenSim's coordinates; joints that
  follow a coordinate (splines, couplers, moving path points) are held by joint equalities, their
  quartic fits' errors in the comments. Muscles: ptl_mj.physics's Thelen 2003 actuators (docs/own_arm.md).

  Credits of the source model: The OpenSim Development Team (Reinbolt, J; Seth, A; Habib, A; Hamner, S) adapted from a model originally created by Kate Holzbaur (11/22/04) License: Creative Commons (CCBY 3.0). You are free to distribute, remix, tweak, and build upon this work, even commercially, as long as you credit us for the original creation. http://creativecommons.org/licenses/by/3.0/
-->
<mujoco model="arm26">
  <!-- inertiafromgeom false: only the <inertial> elements give mass (the geoms are for show) -->
  <!-- balanceinertia: a principal inertia above the sum of the other two (not a rigid body's) is
       replaced by their mean, as the comment of such a body says -->
  <compiler angle="radian" autolimits="true" inertiafromgeom="false" balanceinertia="true"/>
  <!-- gravity: the .osim's 0 -9.8066 0 (OpenSim's y up), turned as the ground; timestep and integrator: the Thelen muscles' layout (docs/own_arm.md) -->
  <option timestep="0.001" integrator="Euler" gravity="0 -1.088751311328906e-15 -9.8066">
    <flag autoreset="disable" contact="disable" island="disable" spring="disable" damper="disable"
          frictionloss="disable"/>
  </option>
  <!-- userdata: the muscles' 4-slot error record, then one slot per actuator -->
  <size nuserdata="10"/>

  <visual>
    <global offwidth="1280" offheight="960"/>
    <headlight ambient="0.4 0.4 0.4" diffuse="0.6 0.6 0.6"/>
  </visual>

  <asset>
    <texture name="sky" type="skybox" builtin="gradient" rgb1="1 1 1" rgb2="0.82 0.85 0.9" width="64" height="64"/>
  </asset>

  <default>
    <!-- soft joint limits as models/arm26.xml -->
    <joint solreflimit="0.004 1" solimplimit="0.95 0.99 0.001"/>
    <geom contype="0" conaffinity="0" rgba="0.85 0.78 0.68 0.45"/>
    <site size="0.004" rgba="0.2 0.2 0.2 1"/>
    <tendon width="0.003" rgba="0.75 0.15 0.15 1"/>
    <general ctrlrange="0 1" dyntype="user" actdim="2" gaintype="fixed" gainprm="0" biastype="user"/>
    <default class="wrap">
      <geom rgba="0.3 0.5 0.9 0.35"/>
      <site size="0.002" rgba="0.3 0.5 0.9 0.6"/>
    </default>
    <default class="marker">
      <site size="0.006" rgba="0.1 0.3 0.8 1"/>
    </default>
    <default class="bone">
      <geom rgba="0.92 0.9 0.85 1"/>
    </default>
  </default>

  <worldbody>
    <light pos="0.2 -1 1.6" dir="0 1 -1"/>
    <!-- side: looks along +y at the model's bounding box at its reference pose -->
    <camera name="side" pos="-0.02371 -1.387 0.5535" xyaxes="1 0 0 0 0 1"/>
    <!-- OpenSim's ground: y up in OpenSim, turned 90 deg about x so that it is MuJoCo's z -->
    <frame name="ground" euler="1.5707963267948966 0 0">
      <!-- base: WeldJoint 'offset', parent frame ground_offset (translation 0 0.8 0, orientation 0 0 0) -->
      <body name="base" pos="0 0.8 0">
        <!-- PathPoint TRIlong-P1 -->
        <site name="TRIlong-P1" pos="-0.05365 -0.01373 0.14723"/>
        <!-- PathPoint BIClong-P1 -->
        <site name="BIClong-P1" pos="-0.039235 0.00347 0.14795"/>
        <!-- PathPoint BIClong-P2 -->
        <site name="BIClong-P2" pos="-0.028945 0.01391 0.15639"/>
        <!-- PathPoint BICshort-P1 -->
        <site name="BICshort-P1" pos="0.004675 -0.01231 0.13475"/>
        <!-- PathPoint BICshort-P2 -->
        <site name="BICshort-P2" pos="-0.007075 -0.04004 0.14507"/>
        <!-- Marker r_acromion -->
        <site name="r_acromion" class="marker" pos="-0.01256 0.04 0.17"/>
        <!-- r_humerus: CustomJoint 'r_shoulder', parent frame base_offset (translation -0.017545 -0.007 0.17, orientation 0 0 0) -->
        <body name="r_humerus" pos="-0.017545 -0.007 0.17">
          <!-- r_shoulder rotation1: coordinate r_shoulder_elev, range -1.57079633 3.14159265 (not clamped in OpenSim: MuJoCo's soft limits act only outside it) -->
          <joint name="r_shoulder_elev" type="hinge" axis="-0.05889802 0.0023 0.99826136" range="-1.57079633 3.14159265"/>
          <!-- mass, mass_center, inertia (about the mass center) -->
          <inertial pos="0 -0.180496 0" mass="1.864572" diaginertia="0.01481 0.004551 0.013193"/>
          <!-- WrapCylinder TRI (translation 0.0028 -0.2919 -0.0069, xyz_body_rotation -0.14015 -0.00628319 0.154985, quadrant all), radius 0.016, length 0.05 (infinite in MuJoCo) -->
          <geom name="TRI" class="wrap" type="cylinder" size="0.016 0.025" pos="0.0028 -0.2919 -0.0069" euler="-0.14015 -0.00628319 0.154985"/>
          <!-- WrapEllipsoid TRIlonghh (translation -0.0078 -0.0041 -0.0014, xyz_body_rotation 3.00162 -0.853466 2.57419, quadrant z), semi-axes 0.035 0.02 0.02: substitute sphere r 0.035 -->
          <geom name="TRIlonghh" class="wrap" type="sphere" size="0.035" pos="-0.0078 -0.0041 -0.0014" euler="3.00162 -0.853466 2.57419"/>
          <!-- WrapEllipsoid BIClonghh (translation 0.0033 0.0073 0.0003, xyz_body_rotation -2.00434 -1.00164 0.975465, quadrant -y), semi-axes 0.025 0.02 0.02: substitute sphere r 0.02 -->
          <geom name="BIClonghh" class="wrap" type="sphere" size="0.02" pos="0.0033 0.0073 0.0003" euler="-2.00434 -1.00164 0.975465"/>
          <!-- PathPoint TRIlong-P2 -->
          <site name="TRIlong-P2" pos="-0.02714 -0.11441 -0.00664"/>
          <!-- PathPoint TRIlong-P3 -->
          <site name="TRIlong-P3" pos="-0.03184 -0.22637 -0.01217"/>
          <!-- PathPoint TRIlong-P4 -->
          <site name="TRIlong-P4" pos="-0.01743 -0.26757 -0.01208"/>
          <!-- PathPoint TRIlat-P1 -->
          <site name="TRIlat-P1" pos="-0.00599 -0.12646 0.00428"/>
          <!-- PathPoint TRIlat-P2 -->
          <site name="TRIlat-P2" pos="-0.02344 -0.14528 0.00928"/>
          <!-- PathPoint TRIlat-P3 -->
          <site name="TRIlat-P3" pos="-0.03184 -0.22637 -0.01217"/>
          <!-- PathPoint TRIlat-P4 -->
          <site name="TRIlat-P4" pos="-0.01743 -0.26757 -0.01208"/>
          <!-- PathPoint TRImed-P1 -->
          <site name="TRImed-P1" pos="-0.00838 -0.13695 -0.00906"/>
          <!-- PathPoint TRImed-P2 -->
          <site name="TRImed-P2" pos="-0.02601 -0.15139 -0.0108"/>
          <!-- PathPoint TRImed-P3 -->
          <site name="TRImed-P3" pos="-0.03184 -0.22637 -0.01217"/>
          <!-- PathPoint TRImed-P4 -->
          <site name="TRImed-P4" pos="-0.01743 -0.26757 -0.01208"/>
          <!-- PathPoint BIClong-P3 -->
          <site name="BIClong-P3" pos="0.02131 0.01793 0.01028"/>
          <!-- PathPoint BIClong-P4 -->
          <site name="BIClong-P4" pos="0.02378 -0.00511 0.01201"/>
          <!-- PathPoint BIClong-P5 -->
          <site name="BIClong-P5" pos="0.01345 -0.02827 0.00136"/>
          <!-- PathPoint BIClong-P6 -->
          <site name="BIClong-P6" pos="0.01068 -0.07736 -0.00165"/>
          <!-- PathPoint BIClong-P7 -->
          <site name="BIClong-P7" pos="0.01703 -0.12125 0.00024"/>
          <!-- PathPoint BIClong-P8 -->
          <site name="BIClong-P8" pos="0.0228 -0.1754 -0.0063"/>
          <!-- PathPoint BICshort-P3 -->
          <site name="BICshort-P3" pos="0.01117 -0.07576 -0.01101"/>
          <!-- PathPoint BICshort-P4 -->
          <site name="BICshort-P4" pos="0.01703 -0.12125 -0.01079"/>
          <!-- PathPoint BICshort-P5 -->
          <site name="BICshort-P5" pos="0.0228 -0.1754 -0.0063"/>
          <!-- PathPoint BRA-P1 -->
          <site name="BRA-P1" pos="0.0068 -0.1739 -0.0036"/>
          <!-- Marker r_humerus_epicondyle -->
          <site name="r_humerus_epicondyle" class="marker" pos="0.005 -0.2904 0.03"/>
          <!-- r_ulna_radius_hand: CustomJoint 'r_elbow', parent frame r_humerus_offset (translation 0.0061 -0.2904 -0.0123, orientation 0 0 0) -->
          <body name="r_ulna_radius_hand" pos="0.0061 -0.2904 -0.0123">
            <!-- r_elbow rotation1: coordinate r_elbow_flex, range 0 2.26892803 (not clamped in OpenSim: MuJoCo's soft limits act only outside it) -->
            <joint name="r_elbow_flex" type="hinge" axis="0.04940001 0.03660001 0.99810825" range="0 2.26892803"/>
            <!-- mass, mass_center, inertia (about the mass center) -->
            <inertial pos="0 -0.181479 0" mass="1.534315" diaginertia="0.019281 0.001571 0.020062"/>
            <!-- PathPoint TRIlong-P5 -->
            <site name="TRIlong-P5" pos="-0.0219 0.01046 -0.00078"/>
            <!-- PathPoint TRIlat-P5 -->
            <site name="TRIlat-P5" pos="-0.0219 0.01046 -0.00078"/>
            <!-- PathPoint TRImed-P5 -->
            <site name="TRImed-P5" pos="-0.0219 0.01046 -0.00078"/>
            <!-- PathPoint BIClong-P9 -->
            <site name="BIClong-P9" pos="0.00751 -0.04839 0.02179"/>
            <!-- PathPoint BICshort-P6 -->
            <site name="BICshort-P6" pos="0.00751 -0.04839 0.02179"/>
            <!-- PathPoint BRA-P2 -->
            <site name="BRA-P2" pos="-0.0032 -0.0239 0.0009"/>
            <!-- Marker r_radius_styloid -->
            <site name="r_radius_styloid" class="marker" pos="-0.0011 -0.23559 0.0943"/>
            <!-- the hand: Marker r_radius_styloid -->
            <site name="hand" pos="-0.0011 -0.23559 0.0943"/>
          </body>
        </body>
      </body>
    </frame>
  </worldbody>

  <!-- OpenSim's GeometryPaths: path points in order, each wrap object in the segment where OpenSim wraps it -->
  <tendon>
    <!-- GeometryPath of TRIlong; wraps fitted against OpenSim 4.6: TRIlonghh sphere r 0.035, no side site in segment 1-2; TRI cylinder, no side site in segment 4-5 (max |dL| 5.91 mm, max |dr| 11.06 mm on the fit's grid, OpenSim's own jumps included) -->
    <spatial name="TRIlong">
      <site site="TRIlong-P1"/>
      <geom geom="TRIlonghh"/>
      <site site="TRIlong-P2"/>
      <site site="TRIlong-P3"/>
      <site site="TRIlong-P4"/>
      <geom geom="TRI"/>
      <site site="TRIlong-P5"/>
    </spatial>
    <!-- GeometryPath of TRIlat; wraps fitted against OpenSim 4.6: TRI cylinder, no side site in segment 4-5 (max |dL| 0.00 mm, max |dr| 0.00 mm on the fit's grid, OpenSim's own jumps included) -->
    <spatial name="TRIlat">
      <site site="TRIlat-P1"/>
      <site site="TRIlat-P2"/>
      <site site="TRIlat-P3"/>
      <site site="TRIlat-P4"/>
      <geom geom="TRI"/>
      <site site="TRIlat-P5"/>
    </spatial>
    <!-- GeometryPath of TRImed; wraps fitted against OpenSim 4.6: TRI cylinder, no side site in segment 4-5 (max |dL| 0.00 mm, max |dr| 0.00 mm on the fit's grid, OpenSim's own jumps included) -->
    <spatial name="TRImed">
      <site site="TRImed-P1"/>
      <site site="TRImed-P2"/>
      <site site="TRImed-P3"/>
      <site site="TRImed-P4"/>
      <geom geom="TRI"/>
      <site site="TRImed-P5"/>
    </spatial>
    <!-- GeometryPath of BIClong; wraps fitted against OpenSim 4.6: BIClonghh sphere r 0.02, no side site in segment 2-3 (max |dL| 1.19 mm, max |dr| 2.99 mm on the fit's grid, OpenSim's own jumps included) -->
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
    <!-- GeometryPath of BICshort -->
    <spatial name="BICshort">
      <site site="BICshort-P1"/>
      <site site="BICshort-P2"/>
      <site site="BICshort-P3"/>
      <site site="BICshort-P4"/>
      <site site="BICshort-P5"/>
      <site site="BICshort-P6"/>
    </spatial>
    <!-- GeometryPath of BRA; wraps fitted against OpenSim 4.6: TRI cylinder, no side site in segment 1-2 (max |dL| 0.02 mm, max |dr| 0.06 mm on the fit's grid, OpenSim's own jumps included) -->
    <spatial name="BRA">
      <site site="BRA-P1"/>
      <geom geom="TRI"/>
      <site site="BRA-P2"/>
    </spatial>
  </tendon>

  <!-- Thelen 2003 muscles, ForceSet order.
       dynprm = max_isometric_force, optimal_fiber_length, tendon_slack_length, pennation_angle, max_contraction_velocity, activation_time_constant, deactivation_time_constant, minimum_activation
       biasprm = tendon_strain_at_max_force, muscle_strain_at_max_force, active_shape, passive_shape, force_velocity_shape, max_lengthening_force, fv_linear_threshold, max_pennation_angle -->
  <actuator>
    <!-- Thelen2003Muscle TRIlong; OpenSim 4.6's defaults for minimum_activation, fv_linear_extrap_threshold, maximum_pennation_angle; not forces: optimal_force 1 -->
    <general name="TRIlong" tendon="TRIlong"
             dynprm="798.52 0.134 0.143 0.20943951 10 0.01 0.04 0.01"
             biasprm="0.033 0.6 0.5 4 0.3 1.8 0.95 1.4706289056333368"/>
    <!-- Thelen2003Muscle TRIlat; OpenSim 4.6's defaults for minimum_activation, fv_linear_extrap_threshold, maximum_pennation_angle; not forces: optimal_force 1 -->
    <general name="TRIlat" tendon="TRIlat"
             dynprm="624.3 0.1138 0.098 0.15707963 10 0.01 0.04 0.01"
             biasprm="0.033 0.6 0.5 4 0.3 1.8 0.95 1.4706289056333368"/>
    <!-- Thelen2003Muscle TRImed; OpenSim 4.6's defaults for minimum_activation, fv_linear_extrap_threshold, maximum_pennation_angle; not forces: optimal_force 1 -->
    <general name="TRImed" tendon="TRImed"
             dynprm="624.3 0.1138 0.0908 0.15707963 10 0.01 0.04 0.01"
             biasprm="0.033 0.6 0.5 4 0.3 1.8 0.95 1.4706289056333368"/>
    <!-- Thelen2003Muscle BIClong; OpenSim 4.6's defaults for minimum_activation, fv_linear_extrap_threshold, maximum_pennation_angle; not forces: optimal_force 1 -->
    <general name="BIClong" tendon="BIClong"
             dynprm="624.3 0.1157 0.2723 0 10 0.01 0.04 0.01"
             biasprm="0.033 0.6 0.5 4 0.3 1.8 0.95 1.4706289056333368"/>
    <!-- Thelen2003Muscle BICshort; OpenSim 4.6's defaults for minimum_activation, fv_linear_extrap_threshold, maximum_pennation_angle; not forces: optimal_force 1 -->
    <general name="BICshort" tendon="BICshort"
             dynprm="435.56 0.1321 0.1923 0 10 0.01 0.04 0.01"
             biasprm="0.033 0.6 0.5 4 0.3 1.8 0.95 1.4706289056333368"/>
    <!-- Thelen2003Muscle BRA; OpenSim 4.6's defaults for minimum_activation, fv_linear_extrap_threshold, maximum_pennation_angle; not forces: optimal_force 1 -->
    <general name="BRA" tendon="BRA"
             dynprm="987.26 0.0858 0.0535 0 10 0.01 0.04 0.01"
             biasprm="0.033 0.6 0.5 4 0.3 1.8 0.95 1.4706289056333368"/>
  </actuator>

  <!-- the coordinates' default_value (dependent joints from their fits) -->
  <keyframe>
    <key name="default" qpos="0 0"/>
  </keyframe>
</mujoco>
