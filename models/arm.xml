<!--
  ptl-mj arm: two links in the sagittal (x-z) plane, four Thelen 2003 muscles (docs/method.md#arm).
  This file is the single home of every physical number in the project.

  Frames: the shoulder is the world origin, x points forward (the side the arm flexes toward),
  z up, gravity -z. theta = (0, 0) hangs straight down; positive angles flex (hinge axis -y).

  The elbow is two hinges in series (upper arm -> light bisector link -> forearm) tied by a
  joint equality, so the bisector link always halves the elbow angle and carries the elbow
  muscles' turning points (paper eq. 9). theta2 = elbow_upper + elbow_lower.

  Muscles: one general actuator per tendon, dyntype/biastype "user", actdim 2
  (mjData.act = [activation, fiber length (m)]), driven by ptl_mj.actuation.
    dynprm  = F0 (N), optimal fiber length (m), tendon slack length (m), pennation at optimum (rad),
              max contraction velocity (optimal lengths/s), tau_act (s), tau_deact (s), min activation
    biasprm = tendon strain at F0, passive fiber strain at F0, KshapeActive, KshapePassive,
              Af, Flen, force-velocity extrapolation threshold, max pennation (rad)
  Curve shapes are OpenSim 4.6's Thelen2003Muscle defaults. userdata is the muscles' scratch:
  a 4-slot error record, then the tendon forces (one per actuator).
-->
<mujoco model="ptl_arm">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.001" integrator="Euler" gravity="0 0 -9.81">
    <!-- autoreset: keep the state when MuJoCo finds it invalid, so the error can name the muscle.
         The rest are features the arm does not use, skipped (the results are bit for bit the same,
         the step about 0.7 us shorter): no geom collides (contype = conaffinity = 0), the arm is one
         kinematic tree (no islands to find), and no joint or tendon has a spring, damper or friction loss -->
    <flag autoreset="disable" contact="disable" island="disable" spring="disable" damper="disable"
          frictionloss="disable"/>
  </option>
  <size nuserdata="8"/>

  <visual>
    <global offwidth="1280" offheight="960"/>
    <headlight ambient="0.4 0.4 0.4" diffuse="0.6 0.6 0.6"/>
  </visual>

  <asset>
    <texture name="sky" type="skybox" builtin="gradient" rgb1="1 1 1" rgb2="0.82 0.85 0.9" width="64" height="64"/>
  </asset>

  <default>
    <joint type="hinge" axis="0 -1 0" solreflimit="0.004 1" solimplimit="0.95 0.99 0.001"/>
    <geom contype="0" conaffinity="0" rgba="0.85 0.78 0.68 0.45"/>
    <site size="0.006" rgba="0.2 0.2 0.2 1"/>
    <tendon width="0.005" rgba="0.75 0.15 0.15 1"/>
    <general ctrlrange="0 1" dyntype="user" actdim="2" gaintype="fixed" gainprm="0" biastype="user"/>
  </default>

  <worldbody>
    <light pos="0.2 -1 1" dir="0 1 -1"/>
    <camera name="side" pos="0.15 -1.3 -0.27" xyaxes="1 0 0 0 0 1"/>
    <camera name="wide" pos="0.1 -2.2 -0.15" xyaxes="1 0 0 0 0 1"/>
    <geom name="trunk" type="box" pos="-0.09 0 -0.05" size="0.06 0.08 0.2" rgba="0.6 0.6 0.65 0.6"/>

    <!-- muscle 1 origin: on the trunk, l11 from the shoulder, perpendicular to the hanging arm -->
    <site name="shoulder_flexor_origin" pos="0.05 0 0"/>
    <!-- muscle 2 origin: on the trunk, l21 below the shoulder, on the line of the hanging arm -->
    <site name="shoulder_extensor_origin" pos="0 0 -0.05"/>

    <body name="upper_arm">
      <joint name="shoulder" range="-0.35 1.57"/>
      <inertial pos="0 0 -0.15" mass="2.0" diaginertia="0.015 0.015 0.000625"/>
      <geom name="upper_arm" type="capsule" fromto="0 0 0 0 0 -0.3" size="0.018"/>
      <site name="shoulder_flexor_insertion" pos="0 0 -0.25"/>
      <site name="shoulder_extensor_insertion" pos="0 0 -0.22"/>
      <!-- elbow muscles' origins, l31 = l41 above the elbow -->
      <site name="elbow_flexor_origin" pos="0 0 -0.18"/>
      <site name="elbow_extensor_origin" pos="0 0 -0.18"/>

      <body name="elbow_bisector" pos="0 0 -0.3">
        <joint name="elbow_upper" range="0 1.3" armature="0.001"/>
        <inertial pos="0 0 0" mass="0.001" diaginertia="1e-7 1e-7 1e-7"/>
        <!-- turning points on the elbow's angular bisector: d33 (flexor side), d43 (extensor side) -->
        <site name="elbow_flexor_via" pos="0.03 0 0"/>
        <site name="elbow_extensor_via" pos="-0.025 0 0"/>

        <body name="forearm">
          <joint name="elbow_lower" range="0 1.3"/>
          <inertial pos="0 0 -0.15" mass="1.8" diaginertia="0.0135 0.0135 0.00036"/>
          <geom name="forearm" type="capsule" fromto="0 0 0 0 0 -0.3" size="0.015"/>
          <!-- elbow muscles' insertions, l32 = l31 and l42 = l41 below the elbow -->
          <site name="elbow_flexor_insertion" pos="0 0 -0.12"/>
          <site name="elbow_extensor_insertion" pos="0 0 -0.12"/>
          <site name="hand" pos="0 0 -0.3" size="0.012" rgba="0.1 0.3 0.8 1"/>
        </body>
      </body>
    </body>
    <!-- the task's current target posture as a translucent ghost arm (mocap: no dynamics, no contacts);
         ptl_mj.suite moves it every step -->
    <body name="target_upper_arm" mocap="true">
      <geom name="target_upper_arm" type="capsule" fromto="0 0 0 0 0 -0.3" size="0.012" rgba="0.2 0.75 0.3 0.3"/>
    </body>
    <body name="target_forearm" mocap="true" pos="0 0 -0.3">
      <geom name="target_forearm" type="capsule" fromto="0 0 0 0 0 -0.3" size="0.010" rgba="0.2 0.75 0.3 0.3"/>
      <site name="target_hand" pos="0 0 -0.3" size="0.010" rgba="0.2 0.75 0.3 0.6"/>
    </body>
  </worldbody>

  <equality>
    <joint name="elbow_bisector" joint1="elbow_lower" joint2="elbow_upper" polycoef="0 1 0 0 0"
           solref="0.002 1" solimp="0.999 0.9999 0.001"/>
  </equality>

  <tendon>
    <spatial name="shoulder_flexor">
      <site site="shoulder_flexor_origin"/>
      <site site="shoulder_flexor_insertion"/>
    </spatial>
    <spatial name="shoulder_extensor">
      <site site="shoulder_extensor_origin"/>
      <site site="shoulder_extensor_insertion"/>
    </spatial>
    <spatial name="elbow_flexor">
      <site site="elbow_flexor_origin"/>
      <site site="elbow_flexor_via"/>
      <site site="elbow_flexor_insertion"/>
    </spatial>
    <spatial name="elbow_extensor">
      <site site="elbow_extensor_origin"/>
      <site site="elbow_extensor_via"/>
      <site site="elbow_extensor_insertion"/>
    </spatial>
  </tendon>

  <!-- paper order: 1 shoulder flexor, 2 shoulder extensor, 3 elbow flexor, 4 elbow extensor -->
  <actuator>
    <general name="shoulder_flexor" tendon="shoulder_flexor"
             dynprm="1000 0.12 0.135 0 10 0.015 0.05 0.01"
             biasprm="0.04 0.6 0.45 5 0.25 1.4 0.95 1.4706289056333368"/>
    <general name="shoulder_extensor" tendon="shoulder_extensor"
             dynprm="800 0.10 0.118 0.15 10 0.015 0.05 0.01"
             biasprm="0.04 0.6 0.45 5 0.25 1.4 0.95 1.4706289056333368"/>
    <general name="elbow_flexor" tendon="elbow_flexor"
             dynprm="700 0.12 0.127 0 10 0.015 0.05 0.01"
             biasprm="0.04 0.6 0.45 5 0.25 1.4 0.95 1.4706289056333368"/>
    <general name="elbow_extensor" tendon="elbow_extensor"
             dynprm="700 0.10 0.187 0.2 10 0.015 0.05 0.01"
             biasprm="0.04 0.6 0.45 5 0.25 1.4 0.95 1.4706289056333368"/>
  </actuator>
</mujoco>
