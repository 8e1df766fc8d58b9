<!--
  The paper's differential-drive robot (Cui et al., section 5: driving-wheel
  radius r = 0.125 m, track b = 0.5 m) for wmr.physics. Every setting and the
  reason for it is in docs/physics.md; the values the paper does not give
  are ours.

  Frames: the chassis body's origin is the midpoint of the driving axle (the
  pose the filter estimates), x forward, y to the left, z up. Positive wheel
  joint velocity rolls the robot forward.
-->
<mujoco model="wmr-paper">
  <compiler angle="radian" autolimits="true"/>
  <!-- Euler (not implicit/implicitfast: their velocity servo gives a
       negative slip that grows with kv); the elliptic friction cone (the
       pyramidal one makes the wheels' sinkage depend on mu); 1 kHz. -->
  <option timestep="0.001" integrator="Euler" cone="elliptic" gravity="0 0 -9.81"/>
  <default>
    <!-- A stiff contact (solref time constant 2 ms: the lateral creep in
         turns is about omega * timeconst / 2 = 0.001 at 1 rad/s). -->
    <geom solref="0.002 1" solimp="0.95 0.99 0.001"/>
  </default>
  <worldbody>
    <body name="chassis" pos="0 0 0.125">
      <freejoint name="root"/>
      <!-- 20 kg, centre of mass 5 cm behind the axle and 2 cm above it:
           the caster carries about 14 % of the weight. Braking at the
           motors' limit pitches the chassis forward with 20 N m against
           gravity's 11 N m about the axle; the front skid (below) catches
           it, where a robot with no front support flips over its wheels. -->
      <inertial pos="-0.05 0 0.02" mass="20" diaginertia="0.45 0.55 0.85"/>
      <geom name="body" type="box" size="0.2 0.2 0.06" pos="-0.05 0 0.06"
            contype="0" conaffinity="0" rgba="0.25 0.45 0.8 1" mass="0"/>
      <!-- Ellipsoid tyres: one contact point (a flat cylinder touches at
           two and scrubs in turns). The armature is the motor's inertia as
           seen at the wheel; without it the servo chatters while a wheel
           slides under Euler. -->
      <body name="left_wheel" pos="0 0.25 0">
        <joint name="left_wheel" type="hinge" axis="0 1 0" armature="0.05"/>
        <geom name="left_tyre" type="ellipsoid" size="0.125 0.03 0.125" mass="1.5"
              friction="1 0.005 0.0001" condim="3" rgba="0.1 0.1 0.1 1"/>
      </body>
      <body name="right_wheel" pos="0 -0.25 0">
        <joint name="right_wheel" type="hinge" axis="0 1 0" armature="0.05"/>
        <geom name="right_tyre" type="ellipsoid" size="0.125 0.03 0.125" mass="1.5"
              friction="1 0.005 0.0001" condim="3" rgba="0.1 0.1 0.1 1"/>
      </body>
      <!-- A ball caster: frictionless (condim 1, and priority 2 so that its
           condim and friction win over the floor's: MuJoCo otherwise takes
           the larger of the two, and the caster drags at mu = 1). It
           carries load and resists nothing sideways, as a swivel caster does
           at speed. A front skid 1 cm above the floor stops a pitch-over. -->
      <geom name="caster" type="sphere" size="0.03" pos="-0.3 0 -0.095" condim="1" priority="2"
            mass="0.2" rgba="0.6 0.6 0.6 1"/>
      <geom name="skid" type="sphere" size="0.03" pos="0.2 0 -0.085" condim="1" priority="2"
            mass="0.1" rgba="0.6 0.6 0.6 1"/>
    </body>
  </worldbody>
  <actuator>
    <!-- Velocity servos with a torque limit of 10 N m at the wheel. -->
    <velocity name="left_motor" joint="left_wheel" kv="5" forcerange="-10 10"/>
    <velocity name="right_motor" joint="right_wheel" kv="5" forcerange="-10 10"/>
  </actuator>
</mujoco>
