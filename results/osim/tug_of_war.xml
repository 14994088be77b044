<!--
  Tug_of_War: converted from Tug_of_War.osim by python -m ptl_mj.osim convert (docs/osim.md).

  Every number is the .osim's unless its comment says how it was derived. OpenSim's y-up ground is
  turned once (frame "ground", 90 deg about x). Joints are named like OpenSim's coordinates; joints that
  follow a coordinate (splines, couplers, moving path points) are held by joint equalities, their
  quartic fits' errors in the comments. Muscles: ptl_mj.physics's Thelen 2003 actuators (docs/own_arm.md).

  Credits of the source model: Author: The OpenSim Teams License: Creative Commons (CCBY 3.0). You are free to distribute, remix, tweak, and build upon this work, even commercially, as long as you credit us for the original creation. http://creativecommons.org/licenses/by/3.0/
-->
<mujoco model="Tug_of_War">
  <!-- inertiafromgeom false: only the <inertial> elements give mass (the geoms are for show) -->
  <!-- balanceinertia: a principal inertia above the sum of the other two (not a rigid body's) is
       replaced by their mean, as the comment of such a body says -->
  <compiler angle="radian" autolimits="true" inertiafromgeom="false" balanceinertia="true"/>
  <!-- gravity: the .osim's 0 -9.80665 0 (OpenSim's y up), turned as the ground; timestep and integrator: the Thelen muscles' layout (docs/own_arm.md) -->
  <option timestep="0.001" integrator="Euler" gravity="0 -1.088756862444029e-15 -9.80665">
    <flag autoreset="disable" contact="disable" island="disable" spring="disable" damper="disable"
          frictionloss="disable"/>
  </option>
  <!-- userdata: the muscles' 4-slot error record, then one slot per actuator -->
  <size nuserdata="6"/>

  <visual>
    <global offwidth="1280" offheight="960"/>
    <headlight ambient="0.4 0.4 0.4" diffuse="0.6 0.6 0.6"/>
  </visual>

  <asset>
    <texture name="sky" type="skybox" builtin="gradient" rgb1="1 1 1" rgb2="0.82 0.85 0.9" width="64" height="64"/>
    <!-- checkered_floor.vtp: 200 vertices, 60 triangles -->
    <mesh name="checkered_floor" inertia="shell" scale="1 1 1"
          vertex="-0.3 0 0.5 -0.3 0 0.4 -0.2 0 0.5 -0.2 0 0.4 -0.2 0 0.5 -0.2 0 0.4 -0.1 0 0.5 -0.1 0 0.4 -0.1 0 0.5 -0.1 0 0.4 5.55112e-17 0 0.5 5.55112e-17 0 0.4 5.55112e-17 0 0.5 5.55112e-17 0 0.4 0.1 0 0.5 0.1 0 0.4 0.1 0 0.5 0.1 0 0.4 0.2 0 0.5 0.2 0 0.4 -0.2 0 0.4 -0.2 0 0.3 -0.1 0 0.4 -0.1 0 0.3 -0.1 0 0.4 -0.1 0 0.3 5.55112e-17 0 0.4 5.55112e-17 0 0.3 5.55112e-17 0 0.4 5.55112e-17 0 0.3 0.1 0 0.4 0.1 0 0.3 0.1 0 0.4 0.1 0 0.3 0.2 0 0.4 0.2 0 0.3 0.2 0 0.4 0.2 0 0.3 0.3 0 0.4 0.3 0 0.3 -0.3 0 0.3 -0.3 0 0.2 -0.2 0 0.3 -0.2 0 0.2 -0.2 0 0.3 -0.2 0 0.2 -0.1 0 0.3 -0.1 0 0.2 -0.1 0 0.3 -0.1 0 0.2 5.55112e-17 0 0.3 5.55112e-17 0 0.2 5.55112e-17 0 0.3 5.55112e-17 0 0.2 0.1 0 0.3 0.1 0 0.2 0.1 0 0.3 0.1 0 0.2 0.2 0 0.3 0.2 0 0.2 -0.2 0 0.2 -0.2 0 0.1 -0.1 0 0.2 -0.1 0 0.1 -0.1 0 0.2 -0.1 0 0.1 5.55112e-17 0 0.2 5.55112e-17 0 0.1 5.55112e-17 0 0.2 5.55112e-17 0 0.1 0.1 0 0.2 0.1 0 0.1 0.1 0 0.2 0.1 0 0.1 0.2 0 0.2 0.2 0 0.1 0.2 0 0.2 0.2 0 0.1 0.3 0 0.2 0.3 0 0.1 -0.3 0 0.1 -0.3 0 0 -0.2 0 0.1 -0.2 0 0 -0.2 0 0.1 -0.2 0 0 -0.1 0 0.1 -0.1 0 0 -0.1 0 0.1 -0.1 0 0 5.55112e-17 0 0.1 5.55112e-17 0 0 5.55112e-17 0 0.1 5.55112e-17 0 0 0.1 0 0.1 0.1 0 0 0.1 0 0.1 0.1 0 0 0.2 0 0.1 0.2 0 0 -0.2 0 0 -0.2 0 -0.1 -0.1 0 0 -0.1 0 -0.1 -0.1 0 0 -0.1 0 -0.1 5.55112e-17 0 0 5.55112e-17 0 -0.1 5.55112e-17 0 0 5.55112e-17 0 -0.1 0.1 0 0 0.1 0 -0.1 0.1 0 0 0.1 0 -0.1 0.2 0 0 0.2 0 -0.1 0.2 0 0 0.2 0 -0.1 0.3 0 0 0.3 0 -0.1 -0.3 0 -0.1 -0.3 0 -0.2 -0.2 0 -0.1 -0.2 0 -0.2 -0.2 0 -0.1 -0.2 0 -0.2 -0.1 0 -0.1 -0.1 0 -0.2 -0.1 0 -0.1 -0.1 0 -0.2 5.55112e-17 0 -0.1 5.55112e-17 0 -0.2 5.55112e-17 0 -0.1 5.55112e-17 0 -0.2 0.1 0 -0.1 0.1 0 -0.2 0.1 0 -0.1 0.1 0 -0.2 0.2 0 -0.1 0.2 0 -0.2 -0.2 0 -0.2 -0.2 0 -0.3 -0.1 0 -0.2 -0.1 0 -0.3 -0.1 0 -0.2 -0.1 0 -0.3 5.55112e-17 0 -0.2 5.55112e-17 0 -0.3 5.55112e-17 0 -0.2 5.55112e-17 0 -0.3 0.1 0 -0.2 0.1 0 -0.3 0.1 0 -0.2 0.1 0 -0.3 0.2 0 -0.2 0.2 0 -0.3 0.2 0 -0.2 0.2 0 -0.3 0.3 0 -0.2 0.3 0 -0.3 -0.3 0 -0.3 -0.3 0 -0.4 -0.2 0 -0.3 -0.2 0 -0.4 -0.2 0 -0.3 -0.2 0 -0.4 -0.1 0 -0.3 -0.1 0 -0.4 -0.1 0 -0.3 -0.1 0 -0.4 5.55112e-17 0 -0.3 5.55112e-17 0 -0.4 5.55112e-17 0 -0.3 5.55112e-17 0 -0.4 0.1 0 -0.3 0.1 0 -0.4 0.1 0 -0.3 0.1 0 -0.4 0.2 0 -0.3 0.2 0 -0.4 -0.2 0 -0.4 -0.2 0 -0.5 -0.1 0 -0.4 -0.1 0 -0.5 -0.1 0 -0.4 -0.1 0 -0.5 5.55112e-17 0 -0.4 5.55112e-17 0 -0.5 5.55112e-17 0 -0.4 5.55112e-17 0 -0.5 0.1 0 -0.4 0.1 0 -0.5 0.1 0 -0.4 0.1 0 -0.5 0.2 0 -0.4 0.2 0 -0.5 0.2 0 -0.4 0.2 0 -0.5 0.3 0 -0.4 0.3 0 -0.5"
          face="3 0 1 3 2 0 11 8 9 11 10 8 19 16 17 19 18 16 23 20 21 23 22 20 31 28 29 31 30 28 39 36 37 39 38 36 43 40 41 43 42 40 51 48 49 51 50 48 59 56 57 59 58 56 63 60 61 63 62 60 71 68 69 71 70 68 79 76 77 79 78 76 83 80 81 83 82 80 91 88 89 91 90 88 99 96 97 99 98 96 103 100 101 103 102 100 111 108 109 111 110 108 119 116 117 119 118 116 123 120 121 123 122 120 131 128 129 131 130 128 139 136 137 139 138 136 143 140 141 143 142 140 151 148 149 151 150 148 159 156 157 159 158 156 163 160 161 163 162 160 171 168 169 171 170 168 179 176 177 179 178 176 183 180 181 183 182 180 191 188 189 191 190 188 199 196 197 199 198 196"/>
    <!-- block.vtp: 24 vertices, 12 triangles -->
    <mesh name="block" inertia="shell" scale="1 1 1"
          vertex="-0.05 -0.05 -0.05 -0.05 -0.05 0.05 -0.05 0.05 -0.05 -0.05 0.05 0.05 0.05 -0.05 -0.05 0.05 -0.05 0.05 0.05 0.05 -0.05 0.05 0.05 0.05 -0.05 -0.05 -0.05 -0.05 -0.05 0.05 0.05 -0.05 -0.05 0.05 -0.05 0.05 -0.05 0.05 -0.05 -0.05 0.05 0.05 0.05 0.05 -0.05 0.05 0.05 0.05 -0.05 -0.05 -0.05 0.05 -0.05 -0.05 -0.05 0.05 -0.05 0.05 0.05 -0.05 -0.05 -0.05 0.05 0.05 -0.05 0.05 -0.05 0.05 0.05 0.05 0.05 0.05"
          face="0 1 3 0 3 2 4 6 7 4 7 5 8 10 11 8 11 9 12 13 15 12 15 14 16 18 19 16 19 17 20 21 23 20 23 22"/>
    <!-- block.vtp scaled 5 1 1 -->
    <mesh name="block-scaled" inertia="shell" scale="5 1 1"
          vertex="-0.05 -0.05 -0.05 -0.05 -0.05 0.05 -0.05 0.05 -0.05 -0.05 0.05 0.05 0.05 -0.05 -0.05 0.05 -0.05 0.05 0.05 0.05 -0.05 0.05 0.05 0.05 -0.05 -0.05 -0.05 -0.05 -0.05 0.05 0.05 -0.05 -0.05 0.05 -0.05 0.05 -0.05 0.05 -0.05 -0.05 0.05 0.05 0.05 0.05 -0.05 0.05 0.05 0.05 -0.05 -0.05 -0.05 0.05 -0.05 -0.05 -0.05 0.05 -0.05 0.05 0.05 -0.05 -0.05 -0.05 0.05 0.05 -0.05 0.05 -0.05 0.05 0.05 0.05 0.05 0.05"
          face="0 1 3 0 3 2 4 6 7 4 7 5 8 10 11 8 11 9 12 13 15 12 15 14 16 18 19 16 19 17 20 21 23 20 23 22"/>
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
    <camera name="side" pos="-2.776e-18 -1.54 0.025" xyaxes="1 0 0 0 0 1"/>
    <!-- OpenSim's ground: y up in OpenSim, turned 90 deg about x so that it is MuJoCo's z -->
    <frame name="ground" euler="1.5707963267948966 0 0">
      <!-- Mesh ground_geom_1 (checkered_floor.vtp) on /ground -->
      <geom name="ground_geom_1" class="bone" type="mesh" mesh="checkered_floor" pos="0 0 0" quat="1 0 0 0"/>
      <!-- Mesh ground_geom_2 (block.vtp) on /ground/ground_geom_frame_2 -->
      <geom name="ground_geom_2" class="bone" type="mesh" mesh="block-scaled" pos="0 0.05 0.35" quat="1 0 0 0"/>
      <!-- Mesh ground_geom_3 (block.vtp) on /ground/ground_geom_frame_3 -->
      <geom name="ground_geom_3" class="bone" type="mesh" mesh="block-scaled" pos="0 0.05 -0.35" quat="1 0 0 0"/>
      <!-- PathPoint muscle1-point1 -->
      <site name="muscle1-point1" pos="0 0.05 -0.35"/>
      <!-- PathPoint muscle2-point1 -->
      <site name="muscle2-point1" pos="0 0.05 0.35"/>
      <!-- block: SliderJoint 'ground_block', parent frame ground_offset (translation 0 0 0, orientation 0 -1.5708 0) -->
      <body name="block" pos="0 0 0" euler="0 -1.5708 0">
        <!-- SliderJoint: along the frames' common x: coordinate block_tz, range -0.3 0.3 -->
        <joint name="block_tz" type="slide" axis="1 0 0" range="-0.3 0.3"/>
        <!-- mass, mass_center, inertia (about the mass center) -->
        <inertial pos="0 0 0" mass="20" diaginertia="0.133333 0.133333 0.133333"/>
        <!-- the joint's child frame block_offset (translation 0 -0.05 0, orientation 0 -1.5708 0) undone -->
        <frame pos="0 0.05 0" quat="0.7071054825112363 0 0.7071080798594735 0">
          <!-- Mesh block_geom_1 (block.vtp) on /bodyset/block -->
          <geom name="block_geom_1" class="bone" type="mesh" mesh="block" pos="0 0 0" quat="1 0 0 0"/>
          <!-- PathPoint muscle1-point2 -->
          <site name="muscle1-point2" pos="0 0 -0.05"/>
          <!-- PathPoint muscle2-point2 -->
          <site name="muscle2-point2" pos="0 0 0.05"/>
        </frame>
      </body>
    </frame>
  </worldbody>

  <!-- OpenSim's GeometryPaths: path points in order, each wrap object in the segment where OpenSim wraps it -->
  <tendon>
    <!-- GeometryPath of muscle1 -->
    <spatial name="muscle1">
      <site site="muscle1-point1"/>
      <site site="muscle1-point2"/>
    </spatial>
    <!-- GeometryPath of muscle2 -->
    <spatial name="muscle2">
      <site site="muscle2-point1"/>
      <site site="muscle2-point2"/>
    </spatial>
  </tendon>

  <!-- Thelen 2003 muscles, ForceSet order.
       dynprm = max_isometric_force, optimal_fiber_length, tendon_slack_length, pennation_angle, max_contraction_velocity, activation_time_constant, deactivation_time_constant, minimum_activation
       biasprm = tendon_strain_at_max_force, muscle_strain_at_max_force, active_shape, passive_shape, force_velocity_shape, max_lengthening_force, fv_linear_threshold, max_pennation_angle -->
  <actuator>
    <!-- Thelen2003Muscle muscle1; OpenSim 4.6's defaults for max_contraction_velocity, activation_time_constant, deactivation_time_constant, minimum_activation, FmaxTendonStrain, FmaxMuscleStrain, KshapeActive, KshapePassive, Af, Flen, fv_linear_extrap_threshold, maximum_pennation_angle; not forces: optimal_force 1, default_activation 1, default_fiber_length 0.25 -->
    <general name="muscle1" tendon="muscle1"
             dynprm="1000 0.1 0.2 0 10 0.015 0.05 0.01"
             biasprm="0.04 0.6 0.45 5 0.25 1.4 0.95 1.4706289056333368"/>
    <!-- Thelen2003Muscle muscle2; OpenSim 4.6's defaults for max_contraction_velocity, activation_time_constant, deactivation_time_constant, minimum_activation, FmaxTendonStrain, FmaxMuscleStrain, KshapeActive, KshapePassive, Af, Flen, fv_linear_extrap_threshold, maximum_pennation_angle; not forces: optimal_force 1, default_activation 0.05, default_fiber_length 0.25 -->
    <general name="muscle2" tendon="muscle2"
             dynprm="1000 0.1 0.2 0 10 0.015 0.05 0.01"
             biasprm="0.04 0.6 0.45 5 0.25 1.4 0.95 1.4706289056333368"/>
  </actuator>

  <!-- the coordinates' default_value (dependent joints from their fits) -->
  <keyframe>
    <key name="default" qpos="0"/>
  </keyframe>
</mujoco>
