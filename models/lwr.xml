<mujoco model="lwr">
  <compiler angle="radian"/>

  <option timestep="0.001" integrator="implicitfast"/>

  <worldbody>
    <light name="light" pos="0 0 3"/>
    <body name="base">
      <inertial pos="0 0 0.055" mass="2.5" diaginertia="0.00558333 0.00558333 0.006125"/>
      <geom name="base_geom" size="0.07 0.055" pos="0 0 0.055" quat="0 1 0 0" type="capsule" contype="2" rgba="0.35 0.35 0.38 1" mass="0"/>
      <body name="link1" pos="0 0 0.11">
        <inertial pos="0 0 0.10025" mass="2.7" diaginertia="0.0118969 0.0118969 0.00570375"/>
        <joint name="j1" range="-2.96706 2.96706" armature="0.1" damping="0.5" limited="true"/>
        <geom name="link1_geom" size="0.065 0.10025" pos="0 0 0.10025" quat="0 1 0 0" type="capsule" contype="2" rgba="1 0.55 0.1 1" mass="0"/>
        <body name="link2" pos="0 0 0.2005">
          <inertial pos="0 0 0.1" mass="2.7" diaginertia="0.0118519 0.0118519 0.00570375"/>
          <joint name="j2" range="-2.0944 2.0944" armature="0.1" damping="0.5" axis="0 1 0" limited="true"/>
          <geom name="link2_geom" size="0.065 0.1" pos="0 0 0.1" quat="0 1 0 0" type="capsule" contype="2" rgba="0.85 0.85 0.85 1" mass="0"/>
          <body name="link3" pos="0 0 0.2">
            <inertial pos="0 0 0.1" mass="2.3" diaginertia="0.00973667 0.00973667 0.00414"/>
            <joint name="j3" range="-2.96706 2.96706" armature="0.05" damping="0.3" limited="true"/>
            <geom name="link3_geom" size="0.06 0.1" pos="0 0 0.1" quat="0 1 0 0" type="capsule" contype="2" rgba="1 0.55 0.1 1" mass="0"/>
            <body name="link4" pos="0 0 0.2">
              <inertial pos="0 0 0.0975" mass="2.3" diaginertia="0.00935813 0.00935813 0.00414"/>
              <joint name="j4" range="-2.0944 2.0944" armature="0.05" damping="0.3" axis="0 1 0" limited="true"/>
              <geom name="link4_geom" size="0.06 0.0975" pos="0 0 0.0975" quat="0 1 0 0" type="capsule" contype="2" rgba="0.85 0.85 0.85 1" mass="0"/>
              <body name="link5" pos="0 0 0.195">
                <inertial pos="0 0 0.0975" mass="1.6" diaginertia="0.00628 0.00628 0.00242"/>
                <joint name="j5" range="-2.96706 2.96706" armature="0.02" damping="0.1" limited="true"/>
                <geom name="link5_geom" size="0.055 0.0975" pos="0 0 0.0975" quat="0 1 0 0" type="capsule" contype="2" rgba="1 0.55 0.1 1" mass="0"/>
                <body name="link6" pos="0 0 0.195">
                  <inertial pos="0 0 0.03" mass="1.2" diaginertia="0.00111 0.00111 0.0015"/>
                  <joint name="j6" range="-2.0944 2.0944" armature="0.02" damping="0.1" axis="0 1 0" limited="true"/>
                  <geom name="link6_geom" size="0.05 0.03" pos="0 0 0.03" quat="0 1 0 0" type="capsule" contype="2" rgba="0.85 0.85 0.85 1" mass="0"/>
                  <body name="link7">
                    <inertial pos="0 0 0.059" mass="0.4" diaginertia="0.000208133 0.000208133 0.00032"/>
                    <joint name="j7" range="-2.96706 2.96706" armature="0.02" damping="0.1" limited="true"/>
                    <geom name="link7_geom" size="0.04 0.019" pos="0 0 0.059" quat="0 1 0 0" type="capsule" contype="2" rgba="1 0.55 0.1 1" mass="0"/>
                    <body name="tool" pos="0 0 0.078">
                      <inertial pos="0 0 0.05" mass="0.3" diaginertia="0.0003175 0.0003175 0.000135"/>
                      <geom name="tool_geom" size="0.03 0.05" pos="0 0 0.05" quat="0 1 0 0" type="capsule" contype="2" rgba="0.2 0.2 0.25 1" mass="0"/>
                      <site name="wrist" size="0.012" rgba="0.1 0.6 1 1"/>
                      <site name="ee" size="0.012" pos="0 0 0.1" rgba="1 0.1 0.1 1"/>
                    </body>
                  </body>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>
    </body>
  </worldbody>

  <actuator>
    <general name="j1_motor" joint="j1" ctrlrange="-176 176" ctrllimited="true"/>
    <general name="j2_motor" joint="j2" ctrlrange="-176 176" ctrllimited="true"/>
    <general name="j3_motor" joint="j3" ctrlrange="-100 100" ctrllimited="true"/>
    <general name="j4_motor" joint="j4" ctrlrange="-100 100" ctrllimited="true"/>
    <general name="j5_motor" joint="j5" ctrlrange="-100 100" ctrllimited="true"/>
    <general name="j6_motor" joint="j6" ctrlrange="-38 38" ctrllimited="true"/>
    <general name="j7_motor" joint="j7" ctrlrange="-38 38" ctrllimited="true"/>
  </actuator>

  <sensor>
    <force site="wrist" name="wrist_force"/>
    <torque site="wrist" name="wrist_torque"/>
  </sensor>
</mujoco>
