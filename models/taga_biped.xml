<!--
  Taga (1991) planar point-foot biped, as used by Catalbas & Morgul.
  Parameters from docs/model.md; biped_mj.physics.model rewrites them from BodyParams.

  Frame: the walking plane is MuJoCo's x-z plane (x forward, z up = the paper's y). Hinge axes
  are +y, so a hinge angle q turns a segment lying along its body's +x to (cos q, 0, -sin q):
  the paper's clockwise angle. The thigh hinges hang from the hip body, which only translates,
  so their angles are the absolute theta1, theta2. The knee hinges are relative:
  q_knee = theta3 - theta1 (right), theta4 - theta2 (left).

  Generalized coordinates: qpos = [x1, x2, theta1, theta3 - theta1, theta2, theta4 - theta2].
  The left leg is drawn 0.12 m behind the right one (along the hinge axis): no effect on the
  planar dynamics.

  MuJoCo's contact solver is off. The ground, the hip damping b1 |theta - pi/2| theta' and the
  knee stopper are actuators whose ctrl is a gate (or a held factor) written every physics step
  by biped_mj.mujoco_engine; their forces are evaluated at every integrator stage.
-->
<mujoco model="taga_biped">
  <compiler angle="radian" autolimits="true" inertiafromgeom="false"/>

  <option timestep="1e-4" integrator="RK4" gravity="0 0 -9.8">
    <flag contact="disable"/>
  </option>

  <default>
    <default class="taga">
      <joint type="hinge" axis="0 1 0" damping="0" armature="0"/>
      <geom type="capsule" contype="0" conaffinity="0" group="1" density="0"/>
      <site group="2" type="sphere" size="0.03"/>
      <default class="thigh">
        <geom size="0.035" fromto="0 0 0 0.5 0 0"/>
      </default>
      <default class="shank">
        <geom size="0.028" fromto="0 0 0 0.6 0 0"/>
      </default>
      <default class="knee">
        <joint damping="10"/>
      </default>
      <default class="motor">
        <motor ctrllimited="false"/>
      </default>
      <!-- gate * (gainprm[1] * length + gainprm[2] * velocity) -->
      <default class="gated">
        <general gaintype="affine" biastype="none" ctrllimited="false"/>
      </default>
    </default>
    <default class="anchor">
      <site group="3" type="sphere" size="0.015" rgba="1 1 0 0.5"/>
    </default>
  </default>

  <asset>
    <material name="right" rgba="0.85 0.33 0.10 1"/>
    <material name="left" rgba="0.00 0.45 0.74 1"/>
    <material name="hip" rgba="0.25 0.25 0.25 1"/>
    <material name="foot" rgba="0.1 0.1 0.1 1"/>
  </asset>

  <worldbody>
    <body name="hip" childclass="taga">
      <joint name="hip_x" type="slide" axis="1 0 0"/>
      <joint name="hip_y" type="slide" axis="0 0 1"/>
      <inertial pos="0 0 0" mass="48" diaginertia="1e-4 1e-4 1e-4"/>
      <geom name="hip" type="sphere" size="0.08" material="hip"/>
      <camera name="side" pos="0 -4 0" xyaxes="1 0 0 0 0 1" mode="trackcom"/>
      <body name="r_thigh" pos="0 0.06 0">
        <joint name="r_hip"/>
        <inertial pos="0.25 0 0" mass="7" diaginertia="1e-6 0.14583333333333334 0.14583333333333334"/>
        <geom name="r_thigh" class="thigh" material="right"/>
        <body name="r_shank" pos="0.5 0 0">
          <joint name="r_knee" class="knee"/>
          <inertial pos="0.3 0 0" mass="4" diaginertia="1e-6 0.12 0.12"/>
          <geom name="r_shank" class="shank" material="right"/>
          <site name="r_foot" pos="0.6 0 0" material="foot"/>
        </body>
      </body>
      <body name="l_thigh" pos="0 -0.06 0">
        <joint name="l_hip"/>
        <inertial pos="0.25 0 0" mass="7" diaginertia="1e-6 0.14583333333333334 0.14583333333333334"/>
        <geom name="l_thigh" class="thigh" material="left"/>
        <body name="l_shank" pos="0.5 0 0">
          <joint name="l_knee" class="knee"/>
          <inertial pos="0.3 0 0" mass="4" diaginertia="1e-6 0.12 0.12"/>
          <geom name="l_shank" class="shank" material="left"/>
          <site name="l_foot" pos="0.6 0 0" material="foot"/>
        </body>
      </body>
    </body>
    <!-- touchdown anchors of the ground springs, moved every physics step -->
    <body name="r_anchor" mocap="true" pos="0 0.06 0">
      <site name="r_anchor" class="anchor"/>
    </body>
    <body name="l_anchor" mocap="true" pos="0 -0.06 0">
      <site name="l_anchor" class="anchor"/>
    </body>
  </worldbody>

  <tendon>
    <!-- length = theta1 + (theta3 - theta1) = theta3: an absolute shank angle -->
    <fixed name="r_ankle">
      <joint joint="r_hip" coef="1"/>
      <joint joint="r_knee" coef="1"/>
    </fixed>
    <fixed name="l_ankle">
      <joint joint="l_hip" coef="1"/>
      <joint joint="l_knee" coef="1"/>
    </fixed>
  </tendon>

  <actuator>
    <!-- Tr1..Tr6 in the paper's order and sign -->
    <motor name="Tr1" class="motor" joint="r_hip" gear="1"/>
    <motor name="Tr2" class="motor" joint="l_hip" gear="1"/>
    <motor name="Tr3" class="motor" joint="r_knee" gear="-1"/>
    <motor name="Tr4" class="motor" joint="l_knee" gear="-1"/>
    <motor name="Tr5" class="motor" tendon="r_ankle" gear="-1"/>
    <motor name="Tr6" class="motor" tendon="l_ankle" gear="-1"/>
    <!-- hip damping -b1 |theta - pi/2| theta': ctrl = |theta - pi/2| at the step start -->
    <general name="r_hip_damping" class="gated" joint="r_hip" gainprm="0 0 -10"/>
    <general name="l_hip_damping" class="gated" joint="l_hip" gainprm="0 0 -10"/>
    <!-- knee stopper (spring form): ctrl = h(-q_knee); torque -kk q - bk q' on the knee -->
    <general name="r_knee_stop" class="gated" joint="r_knee" gainprm="0 -10000 -1000"/>
    <general name="l_knee_stop" class="gated" joint="l_knee" gainprm="0 -10000 -1000"/>
    <!-- ground spring-damper at each foot, relative to its anchor:
         x: gate (-kg dx - bg vx); y: gate (-kg dy) and gate_down (-bg vy) -->
    <general name="r_ground_x" class="gated" site="r_foot" refsite="r_anchor" gear="1 0 0 0 0 0"
             gainprm="0 -10000 -1000"/>
    <general name="r_ground_y" class="gated" site="r_foot" refsite="r_anchor" gear="0 0 1 0 0 0"
             gainprm="0 -10000 0"/>
    <general name="r_ground_damper" class="gated" site="r_foot" refsite="r_anchor"
             gear="0 0 1 0 0 0" gainprm="0 0 -1000"/>
    <general name="l_ground_x" class="gated" site="l_foot" refsite="l_anchor" gear="1 0 0 0 0 0"
             gainprm="0 -10000 -1000"/>
    <general name="l_ground_y" class="gated" site="l_foot" refsite="l_anchor" gear="0 0 1 0 0 0"
             gainprm="0 -10000 0"/>
    <general name="l_ground_damper" class="gated" site="l_foot" refsite="l_anchor"
             gear="0 0 1 0 0 0" gainprm="0 0 -1000"/>
  </actuator>

  <keyframe>
    <!-- the paper's initial state: hip at (0, 1.09), theta1 = theta3 = 0.45 pi,
         theta2 = theta4 = 0.57 pi, at rest -->
    <key name="home" qpos="0 1.09 1.413716694115407 0 1.7907078125461822 0"/>
  </keyframe>
</mujoco>
