<!--
  leg6dof9musc: converted from leg6dof9musc.osim by python -m ptl_mj.osim convert (docs/osim.md).

  Every number is the .osim's unless its comment says how it was derived. OpenSim's y-up ground is
  turned once (frame "ground", 90 deg about x). Joints are named like OpenSim's coordinates; joints that
  follow a coordinate (splines, couplers, moving path points) are held by joint equalities, their
  quartic fits' errors in the comments. Muscles: ptl_mj.physics's Thelen 2003 actuators (docs/own_arm.md).

  Credits of the source model: Delp S.L., Loan J.P., Hoy M.G., Zajac F.E., Topp E.L., Rosen J.M., Thelen D.G., Anderson F.C., Seth A., Reinbolt J.A. Notes: 2D, 6 DOF leg model adpated by Jeff Reinbolt and Ajay Seth based on gait2354.osim Frank C. Anderson, and Scott L. Delp, Stanford University. Lower extremity joint defintions based on Delp et al. (1990). Low back joint and anthropometry based on Anderson and Pandy (1999, 2001). Planar knee model of Yamaguchi and Zajac (1989). Seth replaced tibia translation constraints with a CustomJoint for the knee and removed the patella to eliminate all kinematic constraints; insertions of the quadrucepts are handled with moving points in the tibia frame as defined by Delp 1990. Number of muscles were reduced by Reinbolt and Anderson to improve simulation speed for demonstrations and is not intended to be used in research. License: Creative Commons (CCBY 3.0). You are free to distribute, remix, tweak, and build upon this work, even commercially, as long as you credit us for the original creation. http://creativecommons.org/licenses/by/3.0/
-->
<mujoco model="leg6dof9musc">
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
  <size nuserdata="13"/>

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
    <camera name="side" pos="0.5601 -2.602 -0.4895" xyaxes="1 0 0 0 0 1"/>
    <!-- OpenSim's ground: y up in OpenSim, turned 90 deg about x so that it is MuJoCo's z -->
    <frame name="ground" euler="1.5707963267948966 0 0">
      <!-- pelvis: CustomJoint 'ground_pelvis', parent frame ground_offset (translation 0.593075 0 0.017089, orientation 0 0 0); rotation2 constant -0.01391361 -->
      <body name="pelvis" pos="0.593075 0 0.017089" quat="0.9999758015296909 0 -0.006956748885229728 0">
        <!-- ground_pelvis translation1: coordinate pelvis_tx, range -1 1 (not clamped in OpenSim: MuJoCo's soft limits act only outside it) -->
        <joint name="pelvis_tx" type="slide" axis="0.9999032072898957 0 -0.013913161085096762" range="-1 1"/>
        <!-- ground_pelvis translation2: coordinate pelvis_ty, range -1 3 (not clamped in OpenSim: MuJoCo's soft limits act only outside it) -->
        <joint name="pelvis_ty" type="slide" axis="0 1 0" range="-1 3"/>
        <!-- ground_pelvis rotation1: coordinate pelvis_tilt, range -1.57079633 1.57079633 (not clamped in OpenSim: MuJoCo's soft limits act only outside it) -->
        <joint name="pelvis_tilt" type="hinge" axis="0.013913161085096762 0 0.9999032072898957" range="-1.57079633 1.57079633"/>
        <!-- mass, mass_center, inertia (about the mass center) -->
        <inertial pos="-0.0739512 0 0" mass="10.75379227" diaginertia="0.1027 0.0870155 0.0578439"/>
        <!-- PathPoint bifemlh_r-P1 -->
        <site name="bifemlh_r-P1" pos="-0.131752 -0.107287 0.0726333"/>
        <!-- PathPoint glut_max2_r-P1 -->
        <site name="glut_max2_r-P1" pos="-0.141103 0.0184094 0.058889"/>
        <!-- PathPoint glut_max2_r-P2 -->
        <site name="glut_max2_r-P2" pos="-0.143928 -0.0543913 0.0956031"/>
        <!-- PathPoint psoas_r-P1 -->
        <site name="psoas_r-P1" pos="-0.0676753 0.0927789 0.030229"/>
        <!-- PathPoint psoas_r-P2 -->
        <site name="psoas_r-P2" pos="-0.0248945 -0.0596212 0.0793903"/>
        <!-- ConditionalPathPoint psoas_r-P3, active for hip_flexion_r in -1.5708 0.785398 -->
        <site name="psoas_r-P3" pos="-0.0301244 -0.0842019 0.0853524"/>
        <!-- PathPoint rect_fem_r-P1 -->
        <site name="rect_fem_r-P1" pos="-0.0308566 -0.0325302 0.101251"/>
        <!-- Marker R.ASIS -->
        <site name="R.ASIS" class="marker" pos="0.00201364 -0.00150927 0.129764"/>
        <!-- Marker L.ASIS -->
        <site name="L.ASIS" class="marker" pos="0.00201364 -0.00150927 -0.132376"/>
        <!-- Marker V.Sacral -->
        <site name="V.Sacral" class="marker" pos="-0.196272 -0.00150988 0.0102176"/>
        <!-- femur_r: CustomJoint 'hip_r', parent frame pelvis_offset (translation -0.0739512 -0.0691397 0.0873398, orientation 0 0 0); rotation2 constant -0.01555646, rotation3 constant -0.07460014 -->
        <body name="femur_r" pos="-0.0739512 -0.0691397 0.0873398" quat="0.9992742038021659 -0.007772741343389319 -0.037290293290919894 0.0002900583276007692">
          <!-- hip_r rotation1: coordinate hip_flexion_r, range -2.0943951 2.0943951 -->
          <joint name="hip_flexion_r" type="hinge" axis="0.07452194717895658 -0.015555832554766494 0.9970980370365718" range="-2.0943951 2.0943951"/>
          <!-- mass, mass_center, inertia (about the mass center) -->
          <inertial pos="0 -0.199543 0" mass="8.54926632" diaginertia="0.169564 0.0444489 0.178809"/>
          <!-- PathPoint bifemsh_r-P1 -->
          <site name="bifemsh_r-P1" pos="0.0058689 -0.247785 0.0274665"/>
          <!-- PathPoint glut_max2_r-P3 -->
          <site name="glut_max2_r-P3" pos="-0.050003 -0.0622103 0.0343917"/>
          <!-- PathPoint glut_max2_r-P4 -->
          <site name="glut_max2_r-P4" pos="-0.018311 -0.119256 0.0491814"/>
          <!-- PathPoint psoas_r-P4 -->
          <site name="psoas_r-P4" pos="0.00187804 -0.0595106 0.00446036"/>
          <!-- PathPoint psoas_r-P5 -->
          <site name="psoas_r-P5" pos="-0.0220671 -0.0700747 0.0122073"/>
          <!-- ConditionalPathPoint rect_fem_r-P2, active for knee_angle_r in -2.61799 -1.45997 -->
          <site name="rect_fem_r-P2" pos="0.0392043 -0.473033 0.00223019"/>
          <!-- PathPoint vas_int_r-P1 -->
          <site name="vas_int_r-P1" pos="0.0340396 -0.225835 0.0363872"/>
          <!-- PathPoint vas_int_r-P2 -->
          <site name="vas_int_r-P2" pos="0.0393216 -0.244616 0.0334527"/>
          <!-- ConditionalPathPoint vas_int_r-P3, active for knee_angle_r in -2.61799 -1.42 -->
          <site name="vas_int_r-P3" pos="0.0402607 -0.473033 0.00645579"/>
          <!-- PathPoint med_gas_r-P1 -->
          <site name="med_gas_r-P1" pos="-0.0223018 -0.461178 -0.0275838"/>
          <!-- ConditionalPathPoint med_gas_r-P2, active for knee_angle_r in -0.785398 0.174533 -->
          <site name="med_gas_r-P2" pos="-0.0352134 -0.472094 -0.0302835"/>
          <!-- Marker R.Thigh.Upper -->
          <site name="R.Thigh.Upper" class="marker" pos="0.00246194 -0.274998 0.0844135"/>
          <!-- Marker R.Thigh.Front -->
          <site name="R.Thigh.Front" class="marker" pos="0.0611316 -0.334334 -0.0116532"/>
          <!-- Marker R.Thigh.Rear -->
          <site name="R.Thigh.Rear" class="marker" pos="0.00830804 -0.396231 0.0764562"/>
          <!-- tibia_r: CustomJoint 'knee_r', parent frame femur_r_offset (translation 0 0 0, orientation 0 0 0) -->
          <body name="tibia_r" pos="-0.0051457727518730585 -0.4645550925622422 0">
            <joint name="knee_r_translation1" type="slide" axis="1 0 0" limited="false"/>
            <joint name="knee_r_translation2" type="slide" axis="0 1 0" limited="false"/>
            <!-- knee_r rotation1: coordinate knee_angle_r, range -2.0943951 0.17453293 -->
            <joint name="knee_angle_r" type="hinge" axis="0 0 1" range="-2.0943951 0.17453293"/>
            <!-- mass, mass_center, inertia (about the mass center) -->
            <inertial pos="0 -0.2098 0" mass="4.67404243" diaginertia="0.0802351 0.00811903 0.0813495"/>
            <!-- PathPoint bifemlh_r-P2 -->
            <site name="bifemlh_r-P2" pos="-0.0338242 -0.0404542 0.0330713"/>
            <!-- PathPoint bifemlh_r-P3 -->
            <site name="bifemlh_r-P3" pos="-0.0262952 -0.0632659 0.0385439"/>
            <!-- PathPoint bifemsh_r-P2 -->
            <site name="bifemsh_r-P2" pos="-0.0338242 -0.0404542 0.0330713"/>
            <!-- PathPoint bifemsh_r-P3 -->
            <site name="bifemsh_r-P3" pos="-0.0262952 -0.0632659 0.0385439"/>
            <!-- PathPoint soleus_r-P1 -->
            <site name="soleus_r-P1" pos="-0.00269695 -0.172268 0.00797847"/>
            <!-- PathPoint tib_ant_r-P1 -->
            <site name="tib_ant_r-P1" pos="0.0201147 -0.182493 0.0129229"/>
            <!-- PathPoint tib_ant_r-P2 -->
            <site name="tib_ant_r-P2" pos="0.0369707 -0.443985 -0.01989"/>
            <!-- Marker R.Shank.Upper -->
            <site name="R.Shank.Upper" class="marker" pos="-0.0328388 -0.08877 0.0717862"/>
            <!-- Marker R.Shank.Front -->
            <site name="R.Shank.Front" class="marker" pos="0.0400457 -0.127228 0.0159831"/>
            <!-- Marker R.Shank.Rear -->
            <site name="R.Shank.Rear" class="marker" pos="-0.0190735 -0.174657 0.0813596"/>
            <!-- patella_r: CustomJoint 'tib_pat_r', parent frame tibia_r_offset (translation 0 0 0, orientation 0 0 0) -->
            <body name="patella_r" pos="0.05552679699033285 -0.02541964458052729 0" quat="0.9999907217742282 0 0 -0.004307710001615829">
              <joint name="tib_pat_r_translation1" type="slide" axis="0.999962887269084 0.00861534006741975 0" limited="false"/>
              <joint name="tib_pat_r_translation2" type="slide" axis="-0.00861534006741975 0.999962887269084 0" limited="false"/>
              <joint name="tib_pat_r_rotation1" type="hinge" axis="0 0 1" limited="false"/>
              <!-- mass, mass_center, inertia (about the mass center) -->
              <inertial pos="0 0 0" mass="0.09191376" diaginertia="0.00110296 0.00110296 0.00110296"/>
            </body>
            <!-- talus_r: CustomJoint 'ankle_r', parent frame tibia_r_offset (translation 0 -0.483203 0, orientation 0 0 0) -->
            <body name="talus_r" pos="0 -0.483203 0">
              <!-- ankle_r rotation1: coordinate ankle_angle_r, range -1.57079633 1.57079633 (not clamped in OpenSim: MuJoCo's soft limits act only outside it) -->
              <joint name="ankle_angle_r" type="hinge" axis="-0.105 -0.174 0.979" range="-1.57079633 1.57079633"/>
              <!-- mass, mass_center, inertia (about the mass center) -->
              <inertial pos="0 0 0" mass="0.12606858" diaginertia="0.00202166 0.00202166 0.00202166"/>
              <!-- calcn_r: WeldJoint 'subtalar_r', parent frame talus_r_offset (translation -0.0620508 -0.0531864 0.0101307, orientation 0 0 0) -->
              <body name="calcn_r" pos="-0.0620508 -0.0531864 0.0101307">
                <!-- mass, mass_center, inertia (about the mass center) -->
                <inertial pos="0.102693 0.0308079 0" mass="1.07224816" diaginertia="0.00090462 0.00361848 0.00361848"/>
                <!-- PathPoint med_gas_r-P3 -->
                <site name="med_gas_r-P3" pos="0 0.0318348 -0.00544272"/>
                <!-- PathPoint soleus_r-P2 -->
                <site name="soleus_r-P2" pos="0 0.0318348 -0.00544272"/>
                <!-- PathPoint tib_ant_r-P3 -->
                <site name="tib_ant_r-P3" pos="0.11974 0.0182793 -0.0313213"/>
                <!-- Marker R.Heel -->
                <site name="R.Heel" class="marker" pos="-0.0153835 0.057641 0.0028005"/>
                <!-- Marker R.Midfoot.Lat -->
                <site name="R.Midfoot.Lat" class="marker" pos="0.127354 0.036139 0.0619193"/>
                <!-- Marker R.Toe.Tip -->
                <site name="R.Toe.Tip" class="marker" pos="0.273085 0.0216892 -0.0191981"/>
                <!-- the hand: Marker R.Toe.Tip -->
                <site name="hand" pos="0.273085 0.0216892 -0.0191981"/>
                <!-- toes_r: WeldJoint 'mtp_r', parent frame calcn_r_offset (translation 0.18382 -0.00205386 0.00102692, orientation 0 0 0) -->
                <body name="toes_r" pos="0.18382 -0.00205386 0.00102692">
                  <!-- mass, mass_center, inertia (about the mass center); its diagonal 0 0 0.00090462 breaks the triangle inequality, MuJoCo's balanceinertia makes each 0.00030154 -->
                  <inertial pos="0.0359425 0.00616157 -0.0184847" mass="0.18614228" diaginertia="0 0 0.00090462"/>
                </body>
              </body>
            </body>
            <!-- MovingPathPoint rect_fem_r-P3: its location functions' values at 0, a slide per moving axis -->
            <body name="rect_fem_r-P3" pos="0.06939942747809431 0.023052897633193393 0.00157322">
              <joint name="rect_fem_r-P3_x" type="slide" axis="1 0 0" limited="false"/>
              <joint name="rect_fem_r-P3_y" type="slide" axis="0 1 0" limited="false"/>
              <!-- 0.001 kg: massless in OpenSim, MuJoCo needs a mass on a moving body -->
              <inertial pos="0 0 0" mass="0.001" diaginertia="1e-12 1e-12 1e-12"/>
              <!-- MovingPathPoint rect_fem_r-P3: at its body's origin -->
              <site name="rect_fem_r-P3" pos="0 0 0"/>
            </body>
            <!-- MovingPathPoint vas_int_r-P4: its location functions' values at 0, a slide per moving axis -->
            <body name="vas_int_r-P4" pos="0.06243750963091558 0.027894801404328484 0.00202271">
              <joint name="vas_int_r-P4_x" type="slide" axis="1 0 0" limited="false"/>
              <joint name="vas_int_r-P4_y" type="slide" axis="0 1 0" limited="false"/>
              <!-- 0.001 kg: massless in OpenSim, MuJoCo needs a mass on a moving body -->
              <inertial pos="0 0 0" mass="0.001" diaginertia="1e-12 1e-12 1e-12"/>
              <!-- MovingPathPoint vas_int_r-P4: at its body's origin -->
              <site name="vas_int_r-P4" pos="0 0 0"/>
            </body>
          </body>
        </body>
      </body>
    </frame>
  </worldbody>

  <!-- joint equalities held near-rigidly (OpenSim's are exact): time constant 2 steps, impedance 0.9999 -->
  <equality>
    <!-- knee_r translation1 = f(knee_angle_r): quartic fit on [-2.094, 0.1745], max error 3.51e-04 m -->
    <joint joint1="knee_r_translation1" joint2="knee_angle_r" polycoef="0 -0.009036632613913303 0.0081685228140926 0.008848373339817464 0.001460851715514972" solref="0.002 1" solimp="0.9999 0.9999 0.001 0.5 2"/>
    <!-- knee_r translation2 = f(knee_angle_r): quartic fit on [-2.094, 0.1745], max error 1.58e-04 m -->
    <joint joint1="knee_r_translation2" joint2="knee_angle_r" polycoef="0 0.0038926713578287713 -0.006207240344334489 0.0012760161629672138 0.0008179748020464275" solref="0.002 1" solimp="0.9999 0.9999 0.001 0.5 2"/>
    <!-- tib_pat_r translation1 = f(knee_angle_r): quartic fit on [-2.094, 0.1745], max error 3.02e-04 m -->
    <joint joint1="tib_pat_r_translation1" joint2="knee_angle_r" polycoef="0 0.004479127214020876 -0.011313742158367378 -0.005129868625920804 -0.001263970277129056" solref="0.002 1" solimp="0.9999 0.9999 0.001 0.5 2"/>
    <!-- tib_pat_r translation2 = f(knee_angle_r): quartic fit on [-2.094, 0.1745], max error 1.38e-04 m -->
    <joint joint1="tib_pat_r_translation2" joint2="knee_angle_r" polycoef="0 -0.0014088597062583282 0.0027358089620239416 0.0017997110396246753 0.00011720420682434558" solref="0.002 1" solimp="0.9999 0.9999 0.001 0.5 2"/>
    <!-- tib_pat_r rotation1 = f(knee_angle_r): quartic fit on [-2.094, 0.1745], max error 2.37e-02 rad -->
    <joint joint1="tib_pat_r_rotation1" joint2="knee_angle_r" polycoef="0 -1.1314471405138002 -1.4948827315804925 -0.8355008739401157 -0.16582560785786526" solref="0.002 1" solimp="0.9999 0.9999 0.001 0.5 2"/>
    <!-- MovingPathPoint rect_fem_r-P3 x_location = f(knee_angle_r): quartic fit on [-2.094, 0.1745], max error 7.52e-04 m -->
    <joint joint1="rect_fem_r-P3_x" joint2="knee_angle_r" polycoef="0 0.05971498968258301 0.0603001012219481 0.03432898565797153 0.006486248101609612" solref="0.002 1" solimp="0.9999 0.9999 0.001 0.5 2"/>
    <!-- MovingPathPoint rect_fem_r-P3 y_location = f(knee_angle_r): quartic fit on [-2.094, 0.1745], max error 1.59e-03 m -->
    <joint joint1="rect_fem_r-P3_y" joint2="knee_angle_r" polycoef="0 -0.015939755317611465 -0.021989152464447236 -0.014123279503904233 -0.003334527558628298" solref="0.002 1" solimp="0.9999 0.9999 0.001 0.5 2"/>
    <!-- MovingPathPoint vas_int_r-P4 x_location = f(knee_angle_r): quartic fit on [-2.094, 0.1745], max error 8.86e-04 m -->
    <joint joint1="vas_int_r-P4_x" joint2="knee_angle_r" polycoef="0 0.06503542846672064 0.06814056791763198 0.03901811428988814 0.0074588755803730675" solref="0.002 1" solimp="0.9999 0.9999 0.001 0.5 2"/>
    <!-- MovingPathPoint vas_int_r-P4 y_location = f(knee_angle_r): quartic fit on [-2.094, 0.1745], max error 1.57e-03 m -->
    <joint joint1="vas_int_r-P4_y" joint2="knee_angle_r" polycoef="0 -0.007933659238323017 -0.011927060480442642 -0.008702120955157162 -0.002286912239760482" solref="0.002 1" solimp="0.9999 0.9999 0.001 0.5 2"/>
  </equality>

  <!-- OpenSim's GeometryPaths: path points in order, each wrap object in the segment where OpenSim wraps it -->
  <tendon>
    <!-- GeometryPath of bifemlh_r -->
    <spatial name="bifemlh_r">
      <site site="bifemlh_r-P1"/>
      <site site="bifemlh_r-P2"/>
      <site site="bifemlh_r-P3"/>
    </spatial>
    <!-- GeometryPath of bifemsh_r -->
    <spatial name="bifemsh_r">
      <site site="bifemsh_r-P1"/>
      <site site="bifemsh_r-P2"/>
      <site site="bifemsh_r-P3"/>
    </spatial>
    <!-- GeometryPath of glut_max2_r -->
    <spatial name="glut_max2_r">
      <site site="glut_max2_r-P1"/>
      <site site="glut_max2_r-P2"/>
      <site site="glut_max2_r-P3"/>
      <site site="glut_max2_r-P4"/>
    </spatial>
    <!-- GeometryPath of psoas_r; ConditionalPathPoint psoas_r-P3 left out everywhere (fitted: max |dL| 19.88 mm, max |dr| 142.40 mm against the exact path) -->
    <spatial name="psoas_r">
      <site site="psoas_r-P1"/>
      <site site="psoas_r-P2"/>
      <site site="psoas_r-P4"/>
      <site site="psoas_r-P5"/>
    </spatial>
    <!-- GeometryPath of rect_fem_r; ConditionalPathPoint rect_fem_r-P2 left out everywhere (fitted: max |dL| 12.91 mm, max |dr| 26.82 mm against the exact path) -->
    <spatial name="rect_fem_r">
      <site site="rect_fem_r-P1"/>
      <site site="rect_fem_r-P3"/>
    </spatial>
    <!-- GeometryPath of vas_int_r; ConditionalPathPoint vas_int_r-P3 left out everywhere (fitted: max |dL| 5.15 mm, max |dr| 14.44 mm against the exact path) -->
    <spatial name="vas_int_r">
      <site site="vas_int_r-P1"/>
      <site site="vas_int_r-P2"/>
      <site site="vas_int_r-P4"/>
    </spatial>
    <!-- GeometryPath of med_gas_r; ConditionalPathPoint med_gas_r-P2 left out everywhere (fitted: max |dL| 9.91 mm, max |dr| 14.51 mm against the exact path) -->
    <spatial name="med_gas_r">
      <site site="med_gas_r-P1"/>
      <site site="med_gas_r-P3"/>
    </spatial>
    <!-- GeometryPath of soleus_r -->
    <spatial name="soleus_r">
      <site site="soleus_r-P1"/>
      <site site="soleus_r-P2"/>
    </spatial>
    <!-- GeometryPath of tib_ant_r -->
    <spatial name="tib_ant_r">
      <site site="tib_ant_r-P1"/>
      <site site="tib_ant_r-P2"/>
      <site site="tib_ant_r-P3"/>
    </spatial>
  </tendon>

  <!-- Thelen 2003 muscles, ForceSet order.
       dynprm = max_isometric_force, optimal_fiber_length, tendon_slack_length, pennation_angle, max_contraction_velocity, activation_time_constant, deactivation_time_constant, minimum_activation
       biasprm = tendon_strain_at_max_force, muscle_strain_at_max_force, active_shape, passive_shape, force_velocity_shape, max_lengthening_force, fv_linear_threshold, max_pennation_angle -->
  <actuator>
    <!-- Thelen2003Muscle bifemlh_r; OpenSim 4.6's defaults for minimum_activation, fv_linear_extrap_threshold, maximum_pennation_angle; not forces: optimal_force 1, min_control 0.01 -->
    <general name="bifemlh_r" tendon="bifemlh_r"
             dynprm="2594 0.12823851 0.38353904 0 10 0.01 0.04 0.01"
             biasprm="0.033 0.6 0.5 4 0.3 1.8 0.95 1.4706289056333368"/>
    <!-- Thelen2003Muscle bifemsh_r; OpenSim 4.6's defaults for minimum_activation, fv_linear_extrap_threshold, maximum_pennation_angle; not forces: optimal_force 1, min_control 0.01 -->
    <general name="bifemsh_r" tendon="bifemsh_r"
             dynprm="960 0.20083733 0.10332094 0.40142573 10 0.01 0.04 0.01"
             biasprm="0.033 0.6 0.5 4 0.3 1.8 0.95 1.4706289056333368"/>
    <!-- Thelen2003Muscle glut_max2_r; OpenSim 4.6's defaults for minimum_activation, fv_linear_extrap_threshold, maximum_pennation_angle; not forces: optimal_force 1, min_control 0.01 -->
    <general name="glut_max2_r" tendon="glut_max2_r"
             dynprm="1944 0.16291391 0.14074875 0 10 0.01 0.04 0.01"
             biasprm="0.033 0.6 0.5 4 0.3 1.8 0.95 1.4706289056333368"/>
    <!-- Thelen2003Muscle psoas_r; OpenSim 4.6's defaults for minimum_activation, fv_linear_extrap_threshold, maximum_pennation_angle; not forces: optimal_force 1, min_control 0.01 -->
    <general name="psoas_r" tendon="psoas_r"
             dynprm="2342 0.10742816 0.17188505 0.13962634 10 0.01 0.04 0.01"
             biasprm="0.033 0.6 0.5 4 0.3 1.8 0.95 1.4706289056333368"/>
    <!-- Thelen2003Muscle rect_fem_r; OpenSim 4.6's defaults for minimum_activation, fv_linear_extrap_threshold, maximum_pennation_angle; not forces: optimal_force 1, min_control 0.01 -->
    <general name="rect_fem_r" tendon="rect_fem_r"
             dynprm="1169 0.1328739 0.36132377 0.08726646 10 0.01 0.04 0.01"
             biasprm="0.033 0.6 0.5 4 0.3 1.8 0.95 1.4706289056333368"/>
    <!-- Thelen2003Muscle vas_int_r; OpenSim 4.6's defaults for minimum_activation, fv_linear_extrap_threshold, maximum_pennation_angle; not forces: optimal_force 1, min_control 0.01 -->
    <general name="vas_int_r" tendon="vas_int_r"
             dynprm="4530 0.12617328 0.13678598 0.05235988 10 0.01 0.04 0.01"
             biasprm="0.033 0.6 0.5 4 0.3 1.8 0.95 1.4706289056333368"/>
    <!-- Thelen2003Muscle med_gas_r; OpenSim 4.6's defaults for minimum_activation, fv_linear_extrap_threshold, maximum_pennation_angle; not forces: optimal_force 1, min_control 0.01 -->
    <general name="med_gas_r" tendon="med_gas_r"
             dynprm="2241 0.10311281 0.41245126 0.29670597 10 0.01 0.04 0.01"
             biasprm="0.033 0.6 0.5 4 0.3 1.8 0.95 1.4706289056333368"/>
    <!-- Thelen2003Muscle soleus_r; OpenSim 4.6's defaults for minimum_activation, fv_linear_extrap_threshold, maximum_pennation_angle; not forces: optimal_force 1, min_control 0.01 -->
    <general name="soleus_r" tendon="soleus_r"
             dynprm="5137 0.092647 0.25477925 0.43633231 10 0.01 0.04 0.01"
             biasprm="0.033 0.6 0.5 4 0.3 1.8 0.95 1.4706289056333368"/>
    <!-- Thelen2003Muscle tib_ant_r; OpenSim 4.6's defaults for minimum_activation, fv_linear_extrap_threshold, maximum_pennation_angle; not forces: optimal_force 1, min_control 0.01 -->
    <general name="tib_ant_r" tendon="tib_ant_r"
             dynprm="1759 0.11005277 0.25042619 0.08726646 10 0.01 0.04 0.01"
             biasprm="0.033 0.6 0.5 4 0.3 1.8 0.95 1.4706289056333368"/>
  </actuator>

  <!-- the coordinates' default_value (dependent joints from their fits) -->
  <keyframe>
    <key name="default" qpos="0.05768549 1.06004667 0.0200194 -0.17539924 0.0071253761455410776 -0.00531892511428834 -0.6469763 -0.0064658128983016 0.0015898040713542311 0.303502229523373 0.09735134 -0.021554067415972777 0.004348954842904475 -0.022813867945118478 0.002096419146291501"/>
  </keyframe>
</mujoco>
