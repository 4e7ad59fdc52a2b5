<mujoco model="panda">
  <compiler angle="radian"/>

  <option timestep="0.001" integrator="implicitfast"/>

  <worldbody>
    <light name="light" pos="0 0 3"/>
    <body name="base">
      <inertial pos="-0.041018 -0.00014 0.049974" quat="0.00630474 0.751245 0.00741775 0.659952" mass="0.629769" diaginertia="0.00430465 0.00387984 0.00313051"/>
      <geom name="base_geom" size="0.09 0.015" pos="-0.075 0 0.06" quat="0.707107 0 -0.707107 0" type="capsule" contype="2" rgba="0.92 0.92 0.92 1" mass="0"/>
      <body name="link1" pos="0 0 0.333">
        <inertial pos="0.003875 0.002081 -0.04762" quat="0.711549 0.00634354 -0.0131122 0.702485" mass="4.97068" diaginertia="0.707137 0.703435 0.00852456"/>
        <joint name="j1" range="-2.8973 2.8973" armature="0.1" damping="0.5" limited="true"/>
        <geom name="link1_geom" size="0.09 0.1415" pos="0 0 -0.1915" quat="0 1 0 0" type="capsule" contype="2" rgba="0.92 0.92 0.92 1" mass="0"/>
        <body name="link2" quat="0.707107 -0.707107 0 0">
          <inertial pos="-0.003141 -0.02872 0.003495" quat="-0.168175 0.828366 -0.122878 0.520027" mass="0.646926" diaginertia="0.0310326 0.0283001 0.00273425"/>
          <joint name="j2" range="-1.7628 1.7628" armature="0.1" damping="0.5" limited="true"/>
          <geom name="link2_geom" size="0.09 0.06" quat="0 1 0 0" type="capsule" contype="2" rgba="0.92 0.92 0.92 1" mass="0"/>
          <body name="link3" pos="0 -0.316 0" quat="0.707107 0.707107 0 0">
            <inertial pos="0.027518 0.039252 -0.066502" quat="0.662769 -0.00678333 0.252053 0.705096" mass="3.2286" diaginertia="0.0415014 0.0414793 0.00124635"/>
            <joint name="j3" range="-2.8973 2.8973" armature="0.1" damping="0.5" limited="true"/>
            <geom name="link3_geom" size="0.09 0.075" pos="0 0 -0.145" quat="0 1 0 0" type="capsule" contype="2" rgba="0.92 0.92 0.92 1" mass="0"/>
            <body name="link4" pos="0.0825 0 0" quat="0.707107 0.707107 0 0">
              <inertial pos="-0.05317 0.104419 0.027454" quat="0.65058 0.529822 -0.0962034 0.535518" mass="3.5879" diaginertia="0.0349596 0.0281483 0.0106201"/>
              <joint name="j4" range="-3.0718 -0.0698" armature="0.1" damping="0.5" limited="true"/>
              <geom name="link4_geom" size="0.09 0.06" quat="0 1 0 0" type="capsule" contype="2" rgba="0.92 0.92 0.92 1" mass="0"/>
              <body name="link5" pos="-0.0825 0.384 0" quat="0.707107 -0.707107 0 0">
                <inertial pos="-0.011953 0.041065 -0.038437" quat="0.987313 -0.0121953 0.0719187 -0.141037" mass="1.22595" diaginertia="0.0367625 0.0288531 0.00803437"/>
                <joint name="j5" range="-2.8973 2.8973" armature="0.02" damping="0.1" limited="true"/>
                <geom name="link5_geom" size="0.09 0.05" pos="0 0 -0.26" quat="0 1 0 0" type="capsule" contype="2" rgba="0.92 0.92 0.92 1" mass="0"/>
                <geom name="link5_geom2" size="0.055 0.07" pos="0 0.08 -0.13" quat="0 1 0 0" type="capsule" contype="2" rgba="0.92 0.92 0.92 1" mass="0"/>
                <body name="link6" quat="0.707107 0.707107 0 0">
                  <inertial pos="0.060149 -0.014117 -0.010517" quat="0.101075 0.59332 0.0287227 0.798079" mass="1.66656" diaginertia="0.00584276 0.00431037 0.00159787"/>
                  <joint name="j6" range="-0.0175 3.7525" armature="0.02" damping="0.1" limited="true"/>
                  <geom name="link6_geom" size="0.08 0.04" pos="0 0 -0.03" quat="0 1 0 0" type="capsule" contype="2" rgba="0.92 0.92 0.92 1" mass="0"/>
                  <body name="link7" pos="0.088 0 0" quat="0.707107 0.707107 0 0">
                    <inertial pos="0.010517 -0.004252 0.061597" quat="0.992939 -0.0762041 0.0733595 -0.0537067" mass="0.735522" diaginertia="0.0127345 0.0101055 0.00451803"/>
                    <joint name="j7" range="-2.8973 2.8973" armature="0.02" damping="0.1" limited="true"/>
                    <geom name="link7_geom" size="0.07 0.07" pos="0 0 0.01" quat="0 1 0 0" type="capsule" contype="2" rgba="0.25 0.25 0.28 1" mass="0"/>
                    <geom name="link7_geom2" size="0.045 0.005" pos="0.04 0.04 0.09" quat="0.707107 0.5 -0.5 0" type="capsule" contype="2" rgba="0.25 0.25 0.28 1" mass="0"/>
                    <body name="tool" pos="0 0 0.107" quat="0 0 0 1">
                      <inertial pos="0.00707107 -0.00707107 0.03" quat="0.653281 0.653281 0.270598 0.270598" mass="0.73" diaginertia="0.0025 0.0017 0.001"/>
                      <geom name="tool_geom" size="0.05 0.075" pos="0 0 0.03" quat="0.707107 -0.5 0.5 0" type="capsule" contype="2" rgba="0.25 0.25 0.28 1" mass="0"/>
                      <site name="wrist" size="0.012" rgba="0.1 0.6 1 1"/>
                      <site name="ee" size="0.012" pos="0 0 0.1034" rgba="1 0.1 0.1 1"/>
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
    <general name="j1_motor" joint="j1" ctrlrange="-87 87" ctrllimited="true"/>
    <general name="j2_motor" joint="j2" ctrlrange="-87 87" ctrllimited="true"/>
    <general name="j3_motor" joint="j3" ctrlrange="-87 87" ctrllimited="true"/>
    <general name="j4_motor" joint="j4" ctrlrange="-87 87" ctrllimited="true"/>
    <general name="j5_motor" joint="j5" ctrlrange="-12 12" ctrllimited="true"/>
    <general name="j6_motor" joint="j6" ctrlrange="-12 12" ctrllimited="true"/>
    <general name="j7_motor" joint="j7" ctrlrange="-12 12" ctrllimited="true"/>
  </actuator>

  <sensor>
    <force site="wrist" name="wrist_force"/>
    <torque site="wrist" name="wrist_torque"/>
  </sensor>
</mujoco>
