<mujoco model="scene_four_base_box">
  <compiler angle="radian"/>

  <option timestep="0.001" integrator="implicitfast"/>

  <size nkey="1"/>

  <worldbody>
    <geom name="floor" size="6 6 0.05" type="plane" conaffinity="3" rgba="0.8 0.8 0.78 1"/>
    <light name="light" pos="0 0 4" type="directional"/>
    <body name="bases">
      <body name="base0_xstage">
        <inertial pos="0 0 0.1" mass="5" diaginertia="0.1 0.1 0.1"/>
        <joint name="base0_x" type="slide" axis="1 0 0"/>
        <body name="base0_ystage">
          <inertial pos="0 0 0.1" mass="5" diaginertia="0.1 0.1 0.1"/>
          <joint name="base0_y" type="slide" axis="0 1 0"/>
          <body name="base0">
            <inertial pos="0 0 0.235" mass="80" diaginertia="2.89933 2.89933 3.33333"/>
            <joint name="base0_yaw"/>
            <geom name="base0_geom" size="0.25 0.25 0.215" pos="0 0 0.235" type="box" contype="0" conaffinity="0" rgba="0.3 0.32 0.36 1" mass="0"/>
            <body name="arm1_base" pos="0.25 0 0.45">
              <inertial pos="0 0 0.055" mass="2.5" diaginertia="0.00558333 0.00558333 0.006125"/>
              <geom name="arm1_base_geom" size="0.07 0.055" pos="0 0 0.055" quat="0 1 0 0" type="capsule" contype="2" rgba="0.35 0.35 0.38 1" mass="0"/>
              <body name="arm1_link1" pos="0 0 0.11">
                <inertial pos="0 0 0.10025" mass="2.7" diaginertia="0.0118969 0.0118969 0.00570375"/>
                <joint name="arm1_j1" range="-2.96706 2.96706" armature="0.1" damping="0.5" limited="true"/>
                <geom name="arm1_link1_geom" size="0.065 0.10025" pos="0 0 0.10025" quat="0 1 0 0" type="capsule" contype="2" rgba="1 0.55 0.1 1" mass="0"/>
                <body name="arm1_link2" pos="0 0 0.2005">
                  <inertial pos="0 0 0.1" mass="2.7" diaginertia="0.0118519 0.0118519 0.00570375"/>
                  <joint name="arm1_j2" range="-2.0944 2.0944" armature="0.1" damping="0.5" axis="0 1 0" limited="true"/>
                  <geom name="arm1_link2_geom" size="0.065 0.1" pos="0 0 0.1" quat="0 1 0 0" type="capsule" contype="2" rgba="0.85 0.85 0.85 1" mass="0"/>
                  <body name="arm1_link3" pos="0 0 0.2">
                    <inertial pos="0 0 0.1" mass="2.3" diaginertia="0.00973667 0.00973667 0.00414"/>
                    <joint name="arm1_j3" range="-2.96706 2.96706" armature="0.05" damping="0.3" limited="true"/>
                    <geom name="arm1_link3_geom" size="0.06 0.1" pos="0 0 0.1" quat="0 1 0 0" type="capsule" contype="2" rgba="1 0.55 0.1 1" mass="0"/>
                    <body name="arm1_link4" pos="0 0 0.2">
                      <inertial pos="0 0 0.0975" mass="2.3" diaginertia="0.00935813 0.00935813 0.00414"/>
                      <joint name="arm1_j4" range="-2.0944 2.0944" armature="0.05" damping="0.3" axis="0 1 0" limited="true"/>
                      <geom name="arm1_link4_geom" size="0.06 0.0975" pos="0 0 0.0975" quat="0 1 0 0" type="capsule" contype="2" rgba="0.85 0.85 0.85 1" mass="0"/>
                      <body name="arm1_link5" pos="0 0 0.195">
                        <inertial pos="0 0 0.0975" mass="1.6" diaginertia="0.00628 0.00628 0.00242"/>
                        <joint name="arm1_j5" range="-2.96706 2.96706" armature="0.02" damping="0.1" limited="true"/>
                        <geom name="arm1_link5_geom" size="0.055 0.0975" pos="0 0 0.0975" quat="0 1 0 0" type="capsule" contype="2" rgba="1 0.55 0.1 1" mass="0"/>
                        <body name="arm1_link6" pos="0 0 0.195">
                          <inertial pos="0 0 0.03" mass="1.2" diaginertia="0.00111 0.00111 0.0015"/>
                          <joint name="arm1_j6" range="-2.0944 2.0944" armature="0.02" damping="0.1" axis="0 1 0" limited="true"/>
                          <geom name="arm1_link6_geom" size="0.05 0.03" pos="0 0 0.03" quat="0 1 0 0" type="capsule" contype="2" rgba="0.85 0.85 0.85 1" mass="0"/>
                          <body name="arm1_link7">
                            <inertial pos="0 0 0.059" mass="0.4" diaginertia="0.000208133 0.000208133 0.00032"/>
                            <joint name="arm1_j7" range="-2.96706 2.96706" armature="0.02" damping="0.1" limited="true"/>
                            <geom name="arm1_link7_geom" size="0.04 0.019" pos="0 0 0.059" quat="0 1 0 0" type="capsule" contype="2" rgba="1 0.55 0.1 1" mass="0"/>
                            <body name="arm1_tool" pos="0 0 0.078">
                              <inertial pos="0 0 0.05" mass="0.3" diaginertia="0.0003175 0.0003175 0.000135"/>
                              <geom name="arm1_tool_geom" size="0.03 0.05" pos="0 0 0.05" quat="0 1 0 0" type="capsule" contype="2" rgba="0.2 0.2 0.25 1" mass="0"/>
                              <site name="arm1_wrist" size="0.012" rgba="0.1 0.6 1 1"/>
                              <site name="arm1_ee" size="0.012" pos="0 0 0.1" rgba="1 0.1 0.1 1"/>
                              <body name="box" pos="0 0 0.1" quat="0.653281 0.270598 -0.653281 -0.270598">
                                <inertial pos="0.106066 0.106066 0" quat="0.5 0.5 -0.5 0.5" mass="3" diaginertia="0.045 0.0325 0.0325"/>
                                <joint name="box_arm1_yaw"/>
                                <geom name="box_geom" size="0.15 0.15 0.1" pos="0.106066 0.106066 0" quat="-0.382683 0 0 0.92388" type="box" contype="2" rgba="0.2 0.7 0.3 1" mass="0"/>
                                <site name="box_arm2_a" size="0.006" pos="0.212132 0 0.025"/>
                                <site name="box_arm2_b" size="0.006" pos="0.212132 0 -0.025"/>
                                <site name="box_arm3_a" size="0.006" pos="0.212132 0.212132 0.025"/>
                                <site name="box_arm3_b" size="0.006" pos="0.212132 0.212132 -0.025"/>
                                <site name="box_arm4_a" size="0.006" pos="0 0.212132 0.025"/>
                                <site name="box_arm4_b" size="0.006" pos="0 0.212132 -0.025"/>
                              </body>
                            </body>
                          </body>
                        </body>
                      </body>
                    </body>
                  </body>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>
      <body name="base1_xstage">
        <inertial pos="0 0 0.1" mass="5" diaginertia="0.1 0.1 0.1"/>
        <joint name="base1_x" type="slide" axis="1 0 0"/>
        <body name="base1_ystage">
          <inertial pos="0 0 0.1" mass="5" diaginertia="0.1 0.1 0.1"/>
          <joint name="base1_y" type="slide" axis="0 1 0"/>
          <body name="base1">
            <inertial pos="0 0 0.235" mass="80" diaginertia="2.89933 2.89933 3.33333"/>
            <joint name="base1_yaw"/>
            <geom name="base1_geom" size="0.25 0.25 0.215" pos="0 0 0.235" type="box" contype="0" conaffinity="0" rgba="0.3 0.32 0.36 1" mass="0"/>
            <body name="arm2_base" pos="0.25 0 0.45">
              <inertial pos="0 0 0.055" mass="2.5" diaginertia="0.00558333 0.00558333 0.006125"/>
              <geom name="arm2_base_geom" size="0.07 0.055" pos="0 0 0.055" quat="0 1 0 0" type="capsule" contype="2" rgba="0.35 0.35 0.38 1" mass="0"/>
              <body name="arm2_link1" pos="0 0 0.11">
                <inertial pos="0 0 0.10025" mass="2.7" diaginertia="0.0118969 0.0118969 0.00570375"/>
                <joint name="arm2_j1" range="-2.96706 2.96706" armature="0.1" damping="0.5" limited="true"/>
                <geom name="arm2_link1_geom" size="0.065 0.10025" pos="0 0 0.10025" quat="0 1 0 0" type="capsule" contype="2" rgba="1 0.55 0.1 1" mass="0"/>
                <body name="arm2_link2" pos="0 0 0.2005">
                  <inertial pos="0 0 0.1" mass="2.7" diaginertia="0.0118519 0.0118519 0.00570375"/>
                  <joint name="arm2_j2" range="-2.0944 2.0944" armature="0.1" damping="0.5" axis="0 1 0" limited="true"/>
                  <geom name="arm2_link2_geom" size="0.065 0.1" pos="0 0 0.1" quat="0 1 0 0" type="capsule" contype="2" rgba="0.85 0.85 0.85 1" mass="0"/>
                  <body name="arm2_link3" pos="0 0 0.2">
                    <inertial pos="0 0 0.1" mass="2.3" diaginertia="0.00973667 0.00973667 0.00414"/>
                    <joint name="arm2_j3" range="-2.96706 2.96706" armature="0.05" damping="0.3" limited="true"/>
                    <geom name="arm2_link3_geom" size="0.06 0.1" pos="0 0 0.1" quat="0 1 0 0" type="capsule" contype="2" rgba="1 0.55 0.1 1" mass="0"/>
                    <body name="arm2_link4" pos="0 0 0.2">
                      <inertial pos="0 0 0.0975" mass="2.3" diaginertia="0.00935813 0.00935813 0.00414"/>
                      <joint name="arm2_j4" range="-2.0944 2.0944" armature="0.05" damping="0.3" axis="0 1 0" limited="true"/>
                      <geom name="arm2_link4_geom" size="0.06 0.0975" pos="0 0 0.0975" quat="0 1 0 0" type="capsule" contype="2" rgba="0.85 0.85 0.85 1" mass="0"/>
                      <body name="arm2_link5" pos="0 0 0.195">
                        <inertial pos="0 0 0.0975" mass="1.6" diaginertia="0.00628 0.00628 0.00242"/>
                        <joint name="arm2_j5" range="-2.96706 2.96706" armature="0.02" damping="0.1" limited="true"/>
                        <geom name="arm2_link5_geom" size="0.055 0.0975" pos="0 0 0.0975" quat="0 1 0 0" type="capsule" contype="2" rgba="1 0.55 0.1 1" mass="0"/>
                        <body name="arm2_link6" pos="0 0 0.195">
                          <inertial pos="0 0 0.03" mass="1.2" diaginertia="0.00111 0.00111 0.0015"/>
                          <joint name="arm2_j6" range="-2.0944 2.0944" armature="0.02" damping="0.1" axis="0 1 0" limited="true"/>
                          <geom name="arm2_link6_geom" size="0.05 0.03" pos="0 0 0.03" quat="0 1 0 0" type="capsule" contype="2" rgba="0.85 0.85 0.85 1" mass="0"/>
                          <body name="arm2_link7">
                            <inertial pos="0 0 0.059" mass="0.4" diaginertia="0.000208133 0.000208133 0.00032"/>
                            <joint name="arm2_j7" range="-2.96706 2.96706" armature="0.02" damping="0.1" limited="true"/>
                            <geom name="arm2_link7_geom" size="0.04 0.019" pos="0 0 0.059" quat="0 1 0 0" type="capsule" contype="2" rgba="1 0.55 0.1 1" mass="0"/>
                            <body name="arm2_tool" pos="0 0 0.078">
                              <inertial pos="0 0 0.05" mass="0.3" diaginertia="0.0003175 0.0003175 0.000135"/>
                              <geom name="arm2_tool_geom" size="0.03 0.05" pos="0 0 0.05" quat="0 1 0 0" type="capsule" contype="2" rgba="0.2 0.2 0.25 1" mass="0"/>
                              <site name="arm2_wrist" size="0.012" rgba="0.1 0.6 1 1"/>
                              <site name="arm2_ee" size="0.012" pos="0 0 0.1" rgba="1 0.1 0.1 1"/>
                              <body name="box_arm2_grip" pos="0 0 0.1" quat="-0.270598 -0.653281 0.270598 0.653281">
                                <inertial pos="0 0 0.01" mass="0.05" diaginertia="2e-05 2e-05 2e-05"/>
                                <joint name="box_arm2_yaw"/>
                                <geom name="box_arm2_grip_geom" size="0.025 0.03" type="cylinder" contype="0" conaffinity="0" rgba="0.9 0.8 0.2 1" mass="0"/>
                                <site name="box_arm2_grip_a" size="0.006" pos="0 0 0.025"/>
                                <site name="box_arm2_grip_b" size="0.006" pos="0 0 -0.025"/>
                              </body>
                            </body>
                          </body>
                        </body>
                      </body>
                    </body>
                  </body>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>
      <body name="base2_xstage">
        <inertial pos="0 0 0.1" mass="5" diaginertia="0.1 0.1 0.1"/>
        <joint name="base2_x" type="slide" axis="1 0 0"/>
        <body name="base2_ystage">
          <inertial pos="0 0 0.1" mass="5" diaginertia="0.1 0.1 0.1"/>
          <joint name="base2_y" type="slide" axis="0 1 0"/>
          <body name="base2">
            <inertial pos="0 0 0.235" mass="80" diaginertia="2.89933 2.89933 3.33333"/>
            <joint name="base2_yaw"/>
            <geom name="base2_geom" size="0.25 0.25 0.215" pos="0 0 0.235" type="box" contype="0" conaffinity="0" rgba="0.3 0.32 0.36 1" mass="0"/>
            <body name="arm3_base" pos="0.25 0 0.45">
              <inertial pos="0 0 0.055" mass="2.5" diaginertia="0.00558333 0.00558333 0.006125"/>
              <geom name="arm3_base_geom" size="0.07 0.055" pos="0 0 0.055" quat="0 1 0 0" type="capsule" contype="2" rgba="0.35 0.35 0.38 1" mass="0"/>
              <body name="arm3_link1" pos="0 0 0.11">
                <inertial pos="0 0 0.10025" mass="2.7" diaginertia="0.0118969 0.0118969 0.00570375"/>
                <joint name="arm3_j1" range="-2.96706 2.96706" armature="0.1" damping="0.5" limited="true"/>
                <geom name="arm3_link1_geom" size="0.065 0.10025" pos="0 0 0.10025" quat="0 1 0 0" type="capsule" contype="2" rgba="1 0.55 0.1 1" mass="0"/>
                <body name="arm3_link2" pos="0 0 0.2005">
                  <inertial pos="0 0 0.1" mass="2.7" diaginertia="0.0118519 0.0118519 0.00570375"/>
                  <joint name="arm3_j2" range="-2.0944 2.0944" armature="0.1" damping="0.5" axis="0 1 0" limited="true"/>
                  <geom name="arm3_link2_geom" size="0.065 0.1" pos="0 0 0.1" quat="0 1 0 0" type="capsule" contype="2" rgba="0.85 0.85 0.85 1" mass="0"/>
                  <body name="arm3_link3" pos="0 0 0.2">
                    <inertial pos="0 0 0.1" mass="2.3" diaginertia="0.00973667 0.00973667 0.00414"/>
                    <joint name="arm3_j3" range="-2.96706 2.96706" armature="0.05" damping="0.3" limited="true"/>
                    <geom name="arm3_link3_geom" size="0.06 0.1" pos="0 0 0.1" quat="0 1 0 0" type="capsule" contype="2" rgba="1 0.55 0.1 1" mass="0"/>
                    <body name="arm3_link4" pos="0 0 0.2">
                      <inertial pos="0 0 0.0975" mass="2.3" diaginertia="0.00935813 0.00935813 0.00414"/>
                      <joint name="arm3_j4" range="-2.0944 2.0944" armature="0.05" damping="0.3" axis="0 1 0" limited="true"/>
                      <geom name="arm3_link4_geom" size="0.06 0.0975" pos="0 0 0.0975" quat="0 1 0 0" type="capsule" contype="2" rgba="0.85 0.85 0.85 1" mass="0"/>
                      <body name="arm3_link5" pos="0 0 0.195">
                        <inertial pos="0 0 0.0975" mass="1.6" diaginertia="0.00628 0.00628 0.00242"/>
                        <joint name="arm3_j5" range="-2.96706 2.96706" armature="0.02" damping="0.1" limited="true"/>
                        <geom name="arm3_link5_geom" size="0.055 0.0975" pos="0 0 0.0975" quat="0 1 0 0" type="capsule" contype="2" rgba="1 0.55 0.1 1" mass="0"/>
                        <body name="arm3_link6" pos="0 0 0.195">
                          <inertial pos="0 0 0.03" mass="1.2" diaginertia="0.00111 0.00111 0.0015"/>
                          <joint name="arm3_j6" range="-2.0944 2.0944" armature="0.02" damping="0.1" axis="0 1 0" limited="true"/>
                          <geom name="arm3_link6_geom" size="0.05 0.03" pos="0 0 0.03" quat="0 1 0 0" type="capsule" contype="2" rgba="0.85 0.85 0.85 1" mass="0"/>
                          <body name="arm3_link7">
                            <inertial pos="0 0 0.059" mass="0.4" diaginertia="0.000208133 0.000208133 0.00032"/>
                            <joint name="arm3_j7" range="-2.96706 2.96706" armature="0.02" damping="0.1" limited="true"/>
                            <geom name="arm3_link7_geom" size="0.04 0.019" pos="0 0 0.059" quat="0 1 0 0" type="capsule" contype="2" rgba="1 0.55 0.1 1" mass="0"/>
                            <body name="arm3_tool" pos="0 0 0.078">
                              <inertial pos="0 0 0.05" mass="0.3" diaginertia="0.0003175 0.0003175 0.000135"/>
                              <geom name="arm3_tool_geom" size="0.03 0.05" pos="0 0 0.05" quat="0 1 0 0" type="capsule" contype="2" rgba="0.2 0.2 0.25 1" mass="0"/>
                              <site name="arm3_wrist" size="0.012" rgba="0.1 0.6 1 1"/>
                              <site name="arm3_ee" size="0.012" pos="0 0 0.1" rgba="1 0.1 0.1 1"/>
                              <body name="box_arm3_grip" pos="0 0 0.1" quat="0.270598 -0.653281 -0.270598 0.653281">
                                <inertial pos="0 0 0.01" mass="0.05" diaginertia="2e-05 2e-05 2e-05"/>
                                <joint name="box_arm3_yaw"/>
                                <geom name="box_arm3_grip_geom" size="0.025 0.03" type="cylinder" contype="0" conaffinity="0" rgba="0.9 0.8 0.2 1" mass="0"/>
                                <site name="box_arm3_grip_a" size="0.006" pos="0 0 0.025"/>
                                <site name="box_arm3_grip_b" size="0.006" pos="0 0 -0.025"/>
                              </body>
                            </body>
                          </body>
                        </body>
                      </body>
                    </body>
                  </body>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>
      <body name="base3_xstage">
        <inertial pos="0 0 0.1" mass="5" diaginertia="0.1 0.1 0.1"/>
        <joint name="base3_x" type="slide" axis="1 0 0"/>
        <body name="base3_ystage">
          <inertial pos="0 0 0.1" mass="5" diaginertia="0.1 0.1 0.1"/>
          <joint name="base3_y" type="slide" axis="0 1 0"/>
          <body name="base3">
            <inertial pos="0 0 0.235" mass="80" diaginertia="2.89933 2.89933 3.33333"/>
            <joint name="base3_yaw"/>
            <geom name="base3_geom" size="0.25 0.25 0.215" pos="0 0 0.235" type="box" contype="0" conaffinity="0" rgba="0.3 0.32 0.36 1" mass="0"/>
            <body name="arm4_base" pos="0.25 0 0.45">
              <inertial pos="0 0 0.055" mass="2.5" diaginertia="0.00558333 0.00558333 0.006125"/>
              <geom name="arm4_base_geom" size="0.07 0.055" pos="0 0 0.055" quat="0 1 0 0" type="capsule" contype="2" rgba="0.35 0.35 0.38 1" mass="0"/>
              <body name="arm4_link1" pos="0 0 0.11">
                <inertial pos="0 0 0.10025" mass="2.7" diaginertia="0.0118969 0.0118969 0.00570375"/>
                <joint name="arm4_j1" range="-2.96706 2.96706" armature="0.1" damping="0.5" limited="true"/>
                <geom name="arm4_link1_geom" size="0.065 0.10025" pos="0 0 0.10025" quat="0 1 0 0" type="capsule" contype="2" rgba="1 0.55 0.1 1" mass="0"/>
                <body name="arm4_link2" pos="0 0 0.2005">
                  <inertial pos="0 0 0.1" mass="2.7" diaginertia="0.0118519 0.0118519 0.00570375"/>
                  <joint name="arm4_j2" range="-2.0944 2.0944" armature="0.1" damping="0.5" axis="0 1 0" limited="true"/>
                  <geom name="arm4_link2_geom" size="0.065 0.1" pos="0 0 0.1" quat="0 1 0 0" type="capsule" contype="2" rgba="0.85 0.85 0.85 1" mass="0"/>
                  <body name="arm4_link3" pos="0 0 0.2">
                    <inertial pos="0 0 0.1" mass="2.3" diaginertia="0.00973667 0.00973667 0.00414"/>
                    <joint name="arm4_j3" range="-2.96706 2.96706" armature="0.05" damping="0.3" limited="true"/>
                    <geom name="arm4_link3_geom" size="0.06 0.1" pos="0 0 0.1" quat="0 1 0 0" type="capsule" contype="2" rgba="1 0.55 0.1 1" mass="0"/>
                    <body name="arm4_link4" pos="0 0 0.2">
                      <inertial pos="0 0 0.0975" mass="2.3" diaginertia="0.00935813 0.00935813 0.00414"/>
                      <joint name="arm4_j4" range="-2.0944 2.0944" armature="0.05" damping="0.3" axis="0 1 0" limited="true"/>
                      <geom name="arm4_link4_geom" size="0.06 0.0975" pos="0 0 0.0975" quat="0 1 0 0" type="capsule" contype="2" rgba="0.85 0.85 0.85 1" mass="0"/>
                      <body name="arm4_link5" pos="0 0 0.195">
                        <inertial pos="0 0 0.0975" mass="1.6" diaginertia="0.00628 0.00628 0.00242"/>
                        <joint name="arm4_j5" range="-2.96706 2.96706" armature="0.02" damping="0.1" limited="true"/>
                        <geom name="arm4_link5_geom" size="0.055 0.0975" pos="0 0 0.0975" quat="0 1 0 0" type="capsule" contype="2" rgba="1 0.55 0.1 1" mass="0"/>
                        <body name="arm4_link6" pos="0 0 0.195">
                          <inertial pos="0 0 0.03" mass="1.2" diaginertia="0.00111 0.00111 0.0015"/>
                          <joint name="arm4_j6" range="-2.0944 2.0944" armature="0.02" damping="0.1" axis="0 1 0" limited="true"/>
                          <geom name="arm4_link6_geom" size="0.05 0.03" pos="0 0 0.03" quat="0 1 0 0" type="capsule" contype="2" rgba="0.85 0.85 0.85 1" mass="0"/>
                          <body name="arm4_link7">
                            <inertial pos="0 0 0.059" mass="0.4" diaginertia="0.000208133 0.000208133 0.00032"/>
                            <joint name="arm4_j7" range="-2.96706 2.96706" armature="0.02" damping="0.1" limited="true"/>
                            <geom name="arm4_link7_geom" size="0.04 0.019" pos="0 0 0.059" quat="0 1 0 0" type="capsule" contype="2" rgba="1 0.55 0.1 1" mass="0"/>
                            <body name="arm4_tool" pos="0 0 0.078">
                              <inertial pos="0 0 0.05" mass="0.3" diaginertia="0.0003175 0.0003175 0.000135"/>
                              <geom name="arm4_tool_geom" size="0.03 0.05" pos="0 0 0.05" quat="0 1 0 0" type="capsule" contype="2" rgba="0.2 0.2 0.25 1" mass="0"/>
                              <site name="arm4_wrist" size="0.012" rgba="0.1 0.6 1 1"/>
                              <site name="arm4_ee" size="0.012" pos="0 0 0.1" rgba="1 0.1 0.1 1"/>
                              <body name="box_arm4_grip" pos="0 0 0.1" quat="0.653281 -0.270598 -0.653281 0.270598">
                                <inertial pos="0 0 0.01" mass="0.05" diaginertia="2e-05 2e-05 2e-05"/>
                                <joint name="box_arm4_yaw"/>
                                <geom name="box_arm4_grip_geom" size="0.025 0.03" type="cylinder" contype="0" conaffinity="0" rgba="0.9 0.8 0.2 1" mass="0"/>
                                <site name="box_arm4_grip_a" size="0.006" pos="0 0 0.025"/>
                                <site name="box_arm4_grip_b" size="0.006" pos="0 0 -0.025"/>
                              </body>
                            </body>
                          </body>
                        </body>
                      </body>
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

  <equality>
    <connect name="box_arm2_connect_a" site1="box_arm2_a" site2="box_arm2_grip_a" solref="0.002" solimp="0.95 0.99"/>
    <connect name="box_arm2_connect_b" site1="box_arm2_b" site2="box_arm2_grip_b" solref="0.002" solimp="0.95 0.99"/>
    <connect name="box_arm3_connect_a" site1="box_arm3_a" site2="box_arm3_grip_a" solref="0.002" solimp="0.95 0.99"/>
    <connect name="box_arm3_connect_b" site1="box_arm3_b" site2="box_arm3_grip_b" solref="0.002" solimp="0.95 0.99"/>
    <connect name="box_arm4_connect_a" site1="box_arm4_a" site2="box_arm4_grip_a" solref="0.002" solimp="0.95 0.99"/>
    <connect name="box_arm4_connect_b" site1="box_arm4_b" site2="box_arm4_grip_b" solref="0.002" solimp="0.95 0.99"/>
  </equality>

  <actuator>
    <general name="base0_x_vel" joint="base0_x" ctrlrange="-2 2" ctrllimited="true" input="vel" biastype="affine" gainprm="2000" biasprm="0 0 -2000"/>
    <general name="base0_y_vel" joint="base0_y" ctrlrange="-2 2" ctrllimited="true" input="vel" biastype="affine" gainprm="2000" biasprm="0 0 -2000"/>
    <general name="base0_yaw_vel" joint="base0_yaw" ctrlrange="-2 2" ctrllimited="true" input="vel" biastype="affine" gainprm="300" biasprm="0 0 -300"/>
    <general name="base1_x_vel" joint="base1_x" ctrlrange="-2 2" ctrllimited="true" input="vel" biastype="affine" gainprm="2000" biasprm="0 0 -2000"/>
    <general name="base1_y_vel" joint="base1_y" ctrlrange="-2 2" ctrllimited="true" input="vel" biastype="affine" gainprm="2000" biasprm="0 0 -2000"/>
    <general name="base1_yaw_vel" joint="base1_yaw" ctrlrange="-2 2" ctrllimited="true" input="vel" biastype="affine" gainprm="300" biasprm="0 0 -300"/>
    <general name="base2_x_vel" joint="base2_x" ctrlrange="-2 2" ctrllimited="true" input="vel" biastype="affine" gainprm="2000" biasprm="0 0 -2000"/>
    <general name="base2_y_vel" joint="base2_y" ctrlrange="-2 2" ctrllimited="true" input="vel" biastype="affine" gainprm="2000" biasprm="0 0 -2000"/>
    <general name="base2_yaw_vel" joint="base2_yaw" ctrlrange="-2 2" ctrllimited="true" input="vel" biastype="affine" gainprm="300" biasprm="0 0 -300"/>
    <general name="base3_x_vel" joint="base3_x" ctrlrange="-2 2" ctrllimited="true" input="vel" biastype="affine" gainprm="2000" biasprm="0 0 -2000"/>
    <general name="base3_y_vel" joint="base3_y" ctrlrange="-2 2" ctrllimited="true" input="vel" biastype="affine" gainprm="2000" biasprm="0 0 -2000"/>
    <general name="base3_yaw_vel" joint="base3_yaw" ctrlrange="-2 2" ctrllimited="true" input="vel" biastype="affine" gainprm="300" biasprm="0 0 -300"/>
    <general name="arm1_j1_motor" joint="arm1_j1" ctrlrange="-176 176" ctrllimited="true"/>
    <general name="arm1_j2_motor" joint="arm1_j2" ctrlrange="-176 176" ctrllimited="true"/>
    <general name="arm1_j3_motor" joint="arm1_j3" ctrlrange="-100 100" ctrllimited="true"/>
    <general name="arm1_j4_motor" joint="arm1_j4" ctrlrange="-100 100" ctrllimited="true"/>
    <general name="arm1_j5_motor" joint="arm1_j5" ctrlrange="-100 100" ctrllimited="true"/>
    <general name="arm1_j6_motor" joint="arm1_j6" ctrlrange="-38 38" ctrllimited="true"/>
    <general name="arm1_j7_motor" joint="arm1_j7" ctrlrange="-38 38" ctrllimited="true"/>
    <general name="arm2_j1_motor" joint="arm2_j1" ctrlrange="-176 176" ctrllimited="true"/>
    <general name="arm2_j2_motor" joint="arm2_j2" ctrlrange="-176 176" ctrllimited="true"/>
    <general name="arm2_j3_motor" joint="arm2_j3" ctrlrange="-100 100" ctrllimited="true"/>
    <general name="arm2_j4_motor" joint="arm2_j4" ctrlrange="-100 100" ctrllimited="true"/>
    <general name="arm2_j5_motor" joint="arm2_j5" ctrlrange="-100 100" ctrllimited="true"/>
    <general name="arm2_j6_motor" joint="arm2_j6" ctrlrange="-38 38" ctrllimited="true"/>
    <general name="arm2_j7_motor" joint="arm2_j7" ctrlrange="-38 38" ctrllimited="true"/>
    <general name="arm3_j1_motor" joint="arm3_j1" ctrlrange="-176 176" ctrllimited="true"/>
    <general name="arm3_j2_motor" joint="arm3_j2" ctrlrange="-176 176" ctrllimited="true"/>
    <general name="arm3_j3_motor" joint="arm3_j3" ctrlrange="-100 100" ctrllimited="true"/>
    <general name="arm3_j4_motor" joint="arm3_j4" ctrlrange="-100 100" ctrllimited="true"/>
    <general name="arm3_j5_motor" joint="arm3_j5" ctrlrange="-100 100" ctrllimited="true"/>
    <general name="arm3_j6_motor" joint="arm3_j6" ctrlrange="-38 38" ctrllimited="true"/>
    <general name="arm3_j7_motor" joint="arm3_j7" ctrlrange="-38 38" ctrllimited="true"/>
    <general name="arm4_j1_motor" joint="arm4_j1" ctrlrange="-176 176" ctrllimited="true"/>
    <general name="arm4_j2_motor" joint="arm4_j2" ctrlrange="-176 176" ctrllimited="true"/>
    <general name="arm4_j3_motor" joint="arm4_j3" ctrlrange="-100 100" ctrllimited="true"/>
    <general name="arm4_j4_motor" joint="arm4_j4" ctrlrange="-100 100" ctrllimited="true"/>
    <general name="arm4_j5_motor" joint="arm4_j5" ctrlrange="-100 100" ctrllimited="true"/>
    <general name="arm4_j6_motor" joint="arm4_j6" ctrlrange="-38 38" ctrllimited="true"/>
    <general name="arm4_j7_motor" joint="arm4_j7" ctrlrange="-38 38" ctrllimited="true"/>
  </actuator>

  <sensor>
    <force site="arm1_wrist" name="arm1_wrist_force"/>
    <torque site="arm1_wrist" name="arm1_wrist_torque"/>
    <force site="arm2_wrist" name="arm2_wrist_force"/>
    <torque site="arm2_wrist" name="arm2_wrist_torque"/>
    <force site="arm3_wrist" name="arm3_wrist_force"/>
    <torque site="arm3_wrist" name="arm3_wrist_torque"/>
    <force site="arm4_wrist" name="arm4_wrist_force"/>
    <torque site="arm4_wrist" name="arm4_wrist_torque"/>
  </sensor>

  <keyframe>
    <key name="home" qpos="0.55 0 3.14159 0 -0.660843 0 1.25249 0 0.979153 0 0 0 0.55 4.71239 0 -0.660843 0 1.25249 0 0.979153 0 0 -0.55 0 6.28319 0 -0.660843 0 1.25249 0 0.979153 0 0 0 -0.55 7.85398 0 -0.660843 0 1.25249 0 0.979153 0 0" ctrl="0 0 0 0 0 0 0 0 0 0 0 0 0 9.84283 0 -11.7131 0 -2.27102 0 0 9.76925 0 -11.9071 0 -2.35832 0 0 9.76925 0 -11.9071 0 -2.35832 0 0 9.76925 0 -11.9071 0 -2.35832 0"/>
  </keyframe>
</mujoco>
