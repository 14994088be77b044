<!--
  A small arm of one's own (docs/own_arm.md): one elbow hinge, a forearm hanging under gravity and
  three Thelen 2003 muscles, two flexors (one with a longer lever) and one extensor wrapped over the
  elbow. Made up for the tests: it goes through load, task, training and render.
-->
<mujoco model="one_joint_three_muscles">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.001" integrator="Euler" gravity="0 0 -9.81">
    <flag contact="disable"/>
  </option>
  <!-- the muscles' scratch: a 4-slot error record, then one slot per actuator -->
  <size nuserdata="7"/>

  <default>
    <joint type="hinge" axis="0 -1 0" solreflimit="0.004 1" solimplimit="0.95 0.99 0.001"/>
    <geom contype="0" conaffinity="0" rgba="0.85 0.78 0.68 0.5"/>
    <site size="0.005" rgba="0.2 0.2 0.2 1"/>
    <tendon width="0.004" rgba="0.75 0.15 0.15 1"/>
    <general ctrlrange="0 1" dyntype="user" actdim="2" gaintype="fixed" gainprm="0" biastype="user"/>
  </default>

  <worldbody>
    <light pos="0 -1 1" dir="0 1 -1"/>
    <camera name="side" pos="0.05 -0.9 -0.05" xyaxes="1 0 0 0 0 1"/>
    <!-- the upper arm, fixed to the world, elbow at the origin -->
    <geom name="upper_arm" type="capsule" fromto="0 0 0.3 0 0 0" size="0.018"/>
    <site name="flexor_origin" pos="0.03 0 0.12"/>
    <site name="long_flexor_origin" pos="0.04 0 0.25"/>
    <site name="extensor_origin" pos="-0.03 0 0.15"/>
    <site name="extensor_side" pos="-0.05 0 0"/>
    <body name="forearm">
      <joint name="elbow" range="-0.3 1.6"/>
      <inertial pos="0 0 -0.15" mass="1.0" diaginertia="0.0075 0.0075 0.0002"/>
      <geom name="forearm" type="capsule" fromto="0 0 0 0 0 -0.3" size="0.015"/>
      <geom name="olecranon" type="cylinder" fromto="0 -0.01 0 0 0.01 0" size="0.02" rgba="0.3 0.5 0.9 0.4"/>
      <site name="flexor_insertion" pos="0.02 0 -0.06"/>
      <site name="long_flexor_insertion" pos="0.025 0 -0.12"/>
      <site name="extensor_insertion" pos="-0.02 0 0.02"/>
      <site name="hand" pos="0 0 -0.3" size="0.01" rgba="0.1 0.3 0.8 1"/>
    </body>
  </worldbody>

  <tendon>
    <spatial name="flexor">
      <site site="flexor_origin"/>
      <site site="flexor_insertion"/>
    </spatial>
    <spatial name="long_flexor">
      <site site="long_flexor_origin"/>
      <site site="long_flexor_insertion"/>
    </spatial>
    <spatial name="extensor">
      <site site="extensor_origin"/>
      <geom geom="olecranon" sidesite="extensor_side"/>
      <site site="extensor_insertion"/>
    </spatial>
  </tendon>

  <!-- dynprm: F0 (N), optimal fiber length (m), tendon slack length (m), pennation (rad), vmax (l_opt/s),
       tau_act (s), tau_deact (s), min activation; biasprm: tendon strain at F0, passive strain at F0,
       KshapeActive, KshapePassive, Af, Flen, fv extrapolation threshold, max pennation (rad) -->
  <actuator>
    <general name="flexor" tendon="flexor"
             dynprm="300 0.12 0.06 0 10 0.01 0.04 0.01"
             biasprm="0.033 0.6 0.5 4 0.3 1.8 0.95 1.4706289056333368"/>
    <general name="long_flexor" tendon="long_flexor"
             dynprm="200 0.2 0.17 0 10 0.01 0.04 0.01"
             biasprm="0.033 0.6 0.5 4 0.3 1.8 0.95 1.4706289056333368"/>
    <general name="extensor" tendon="extensor"
             dynprm="400 0.1 0.05 0 10 0.01 0.04 0.01"
             biasprm="0.033 0.6 0.5 4 0.3 1.8 0.95 1.4706289056333368"/>
  </actuator>
</mujoco>
