<?xml version="1.0"?>
<!--
  vinerow's ROS 1 nodes, the same set `vinerow ros up` starts (docs/ros.md, "Launch file").
  Needs the generated package `vinerow` on ROS_PACKAGE_PATH (once per shell: eval "$(vinerow ros env)");
  run it with `roslaunch $(vinerow ros launch-file)` or include it from your own launch file:
    <include file="$(find vinerow)/launch/vinerow.launch"><arg name="joy" value="false"/></include>
-->
<launch>
  <!-- which nodes (default: plane, motion, joy, odom, as `vinerow ros up`) -->
  <arg name="plane" default="true"/>
  <arg name="motion" default="true"/>
  <arg name="joy" default="true"/>
  <arg name="odom" default="true"/>
  <arg name="gamepad" default="false"/>
  <arg name="sim" default="false"/>
  <!-- /robot_description + robot_state_publisher (base_link -> LatCam_link); false if your robot already has one -->
  <arg name="robot_description" default="true"/>
  <!-- also publish LatCam_link -> LatCam_depth_frame -> LatCam_depth_optical_frame (no realsense2_camera running) -->
  <arg name="camera_chain" default="$(arg sim)"/>
  <!-- the depth cloud (realsense2_camera with camera:=LatCam publishes /LatCam/depth/color/points) -->
  <arg name="cloud" default="/LatCam/depth/color/points"/>
  <!-- the record toggle's size budget per bag (MB; the recording splits there) and its folder -->
  <arg name="record_max_mb" default="1024"/>
  <arg name="record_dir" default=""/>  <!-- empty: $ROS_HOME/bags -->
  <arg name="respawn" default="false"/>
  <arg name="output" default="screen"/>

  <group if="$(arg robot_description)">
    <param if="$(arg camera_chain)" name="robot_description" textfile="$(find vinerow)/urdf/vinerow_camera_chain.urdf"/>
    <param unless="$(arg camera_chain)" name="robot_description" textfile="$(find vinerow)/urdf/vinerow.urdf"/>
    <node pkg="robot_state_publisher" type="robot_state_publisher" name="robot_state_publisher"
          respawn="$(arg respawn)"/>
  </group>

  <node if="$(arg plane)" pkg="vinerow" type="plane" name="plane_detection" output="$(arg output)"
        respawn="$(arg respawn)">
    <remap from="/LatCam/depth/color/points" to="$(arg cloud)"/>
  </node>
  <node if="$(arg motion)" pkg="vinerow" type="motion" name="motion_control" output="$(arg output)"
        respawn="$(arg respawn)"/>
  <node if="$(arg joy)" pkg="vinerow" type="joy" name="control_joy" output="$(arg output)" respawn="$(arg respawn)">
    <param name="record_max_mb" value="$(arg record_max_mb)"/>
    <param name="record_dir" value="$(arg record_dir)"/>
  </node>
  <node if="$(arg gamepad)" pkg="vinerow" type="gamepad" name="gamepad" output="$(arg output)"
        respawn="$(arg respawn)"/>
  <node if="$(arg odom)" pkg="vinerow" type="odom" name="odom_publisher" output="$(arg output)"
        respawn="$(arg respawn)"/>
  <node if="$(arg sim)" pkg="vinerow" type="sim" name="vinerow_sim" output="$(arg output)"
        respawn="$(arg respawn)">
    <remap from="/LatCam/depth/color/points" to="$(arg cloud)"/>
  </node>
</launch>
